//! The closed loop the flight tests fly: the simulator's sensor frames
//! become HIL_SENSOR and HIL_GPS messages for the [`Pilot`], its
//! HIL_ACTUATOR_CONTROLS drive the simulator, and commands, missions and
//! setpoint streams arrive through the [`Services`] as a ground station
//! would send them. Ground truth (`sim.flight.state`) is for assertions only.
//! The test crate provides the counting allocator (`allocations`).

#![allow(dead_code)]

use std::time::Duration;

use dirigible::autopilot::params::{Params, Value};
use dirigible::autopilot::pilot::{Pilot, Report};
use dirigible::autopilot::{Commander, GeoPoint, Outcome, Px4Mode, Request};
use dirigible::battery::Battery;
use dirigible::config::{self, Scenario, Source};
use dirigible::environment::geodesy::{Geodetic, LocalFrame};
use dirigible::failures::Failures;
use dirigible::link::hil::{self, Latest};
use dirigible::model::cache::{self, CachePolicy};
use dirigible::simulator::Simulator;
use dirigible::vehicle::telemetry::StreamProfile;
use dirigible::vehicle::{Identity, Outgoing, Sender, Services};
use mavlink::dialects::common::{
    COMMAND_LONG_DATA, HEARTBEAT_DATA, MISSION_COUNT_DATA, MISSION_ITEM_INT_DATA, MavCmd, MavFrame,
    MavMessage, MavMissionResult, MavMissionType, MavResult, MavType,
};
use nalgebra::{Vector2, Vector3};

use super::allocations::count as allocations;

pub const HOME: (f64, f64, f64) = (47.397_742, 8.545_594, 488.0);
pub const GCS: Sender = Sender {
    link: 0,
    system_id: 245,
    component_id: 190,
};

pub fn home() -> GeoPoint {
    GeoPoint {
        lat_deg: HOME.0,
        lon_deg: HOME.1,
        alt_msl_m: HOME.2,
    }
}

/// A point `north`, `east` metres from home, for mission items.
pub fn geo(north: f64, east: f64) -> (i32, i32) {
    let frame = LocalFrame::new(Geodetic::from_degrees(HOME.0, HOME.1, HOME.2));
    let g = frame.ned_to_geodetic(&Vector3::new(north, east, 0.0));
    (
        (g.lat_deg() * 1e7).round() as i32,
        (g.lon_deg() * 1e7).round() as i32,
    )
}

pub struct Flight {
    pub sim: Simulator,
    pub pilot: Pilot,
    pub services: Services,
    pub latest: Latest,
    pub out: Vec<Outgoing>,
    pub reports: Vec<Report>,
    pub now: Duration,
    /// MISSION_ITEM_REACHED seqs in the order sent, and the STATUSTEXTs.
    pub reached: Vec<u16>,
    pub texts: Vec<String>,
    /// Send a GCS heartbeat every second.
    pub gcs_alive: bool,
    pub last_controls: [f32; 16],
    /// Heap allocations made inside `Pilot::update`.
    pub update_allocations: u64,
}

impl Flight {
    pub fn new(model: &str, scenario_env: &str, params: &[(&str, Value)]) -> Self {
        Self::seeded(model, scenario_env, params, 7)
    }

    /// A flight whose sensor noise and turbulence are drawn from `seed`.
    pub fn seeded(model: &str, scenario_env: &str, params: &[(&str, Value)], seed: u64) -> Self {
        let loaded = config::load_model(model).expect("shipped model");
        let (reduced, _) = cache::load_or_build(&loaded, &CachePolicy::user_default(), &|_| {})
            .expect("model builds");
        let text = format!(
            "model = \"{model}\"\nduration_s = 1.0\nseed = {seed}\n[initial]\non_ground = true\n\
             [environment]\nground = true\n{scenario_env}\n"
        );
        let scenario = Scenario::parse(Source::new("test.toml", &text)).expect("scenario");
        let mut sim = Simulator::new(reduced, scenario, HOME, 2026.9, Failures::default())
            .expect("simulator");
        let mut p = Params::default();
        for (name, value) in params {
            p.set(name, *value).expect("valid parameter");
        }
        // The model's pack, of the capacity the parameters say it has.
        if let Some(spec) = &loaded.file.battery {
            let mut spec = spec.clone();
            spec.capacity_mah = f64::from(p.float("BAT1_CAPACITY"));
            sim = sim.with_battery(Battery::new(&spec, &loaded.file.thrusters));
        }
        let pilot = Pilot::new(&sim.flight.model.reduced.airframe, &p, home());
        let motors = sim.flight.model.reduced.airframe.motor_channels();
        let services =
            Services::new(Identity::default(), &[StreamProfile::Onboard], p).with_motors(motors);
        Flight {
            sim,
            pilot,
            services,
            latest: Latest::default(),
            out: Vec::new(),
            reports: Vec::with_capacity(8),
            now: Duration::ZERO,
            reached: Vec::new(),
            texts: Vec::new(),
            gcs_alive: true,
            last_controls: [0.0; 16],
            update_allocations: 0,
        }
    }

    /// One 4 ms lockstep period, as the daemon runs it.
    pub fn step(&mut self) {
        let frame = self.sim.sample();
        self.latest.update(&frame);
        self.pilot
            .sensor(&hil::hil_sensor(&frame, &self.latest, false));
        if let Some(fix) = &frame.gps {
            self.pilot.gps(&hil::hil_gps(fix, frame.time_us));
        }
        if let Some(r) = self.sim.power() {
            self.pilot.power(r.voltage_v as f32, r.current_a as f32);
        }
        self.now = Duration::from_micros(frame.time_us);
        let before = allocations();
        let c = self
            .pilot
            .update(self.now, &self.services.uplink(self.now), &mut self.reports);
        self.update_allocations += allocations() - before;
        self.services.report(&mut self.reports, &mut self.out);
        if self.gcs_alive && frame.time_us.is_multiple_of(1_000_000) {
            let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA {
                mavtype: MavType::MAV_TYPE_GCS,
                ..HEARTBEAT_DATA::DEFAULT
            });
            self.handle(&heartbeat);
        }
        self.services
            .tick(self.now, self.pilot.status(), &mut self.out);
        self.collect();
        let controls = hil::controls(&c).expect("valid controls");
        self.last_controls = c.controls;
        self.sim.advance(&controls).expect("physics steps");
    }

    pub fn handle(&mut self, message: &MavMessage) {
        let st = self.pilot.status().clone();
        self.services
            .handle(self.now, GCS, message, &st, &mut self.pilot, &mut self.out);
    }

    pub fn collect(&mut self) {
        for o in self.out.drain(..) {
            match &o.message {
                MavMessage::MISSION_ITEM_REACHED(r) => self.reached.push(r.seq),
                MavMessage::STATUSTEXT(s) => {
                    let text = s.text.to_str().unwrap_or("").to_string();
                    self.texts.push(text);
                }
                _ => {}
            }
        }
    }

    pub fn run_for(&mut self, seconds: f64, mut each: impl FnMut(&Flight)) {
        let end = self.now + Duration::from_secs_f64(seconds);
        while self.now < end {
            self.step();
            each(self);
        }
    }

    /// Runs until `done` or `timeout` seconds have passed; returns the time taken.
    pub fn run_until(
        &mut self,
        timeout: f64,
        mut each: impl FnMut(&Flight),
        done: impl Fn(&Flight) -> bool,
    ) -> Option<f64> {
        let start = self.now;
        let end = start + Duration::from_secs_f64(timeout);
        while self.now < end {
            self.step();
            each(self);
            if done(self) {
                return Some((self.now - start).as_secs_f64());
            }
        }
        None
    }

    /// A COMMAND_LONG from the ground station; its COMMAND_ACK's result.
    pub fn command(&mut self, command: MavCmd, p: [f32; 7]) -> MavResult {
        self.handle(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            param1: p[0],
            param2: p[1],
            param3: p[2],
            param4: p[3],
            param5: p[4],
            param6: p[5],
            param7: p[6],
            command,
            target_system: 1,
            target_component: 1,
            confirmation: 0,
        }));
        let mut result = None;
        for o in &self.out {
            if let MavMessage::COMMAND_ACK(a) = &o.message
                && a.command == command
            {
                result = Some(a.result);
            }
        }
        self.collect();
        result.expect("every command is acknowledged")
    }

    pub fn request(&mut self, r: Request) -> Outcome {
        self.pilot.request(r)
    }

    /// Truth: position NED from the simulator's home, m.
    pub fn truth_position(&self) -> Vector3<f64> {
        self.sim.flight.state.position
    }

    pub fn truth_velocity_ned(&self) -> Vector3<f64> {
        let s = &self.sim.flight.state;
        s.attitude.transform_vector(&s.velocity)
    }

    /// Waits for the estimator's pre-arm health, then arms.
    pub fn arm(&mut self) {
        let ready = self.run_until(120.0, |_| {}, |f| f.pilot.status().health.prearm_ok);
        assert!(ready.is_some(), "pre-arm checks never passed");
        assert_eq!(
            self.request(Request::Arm { force: false }),
            Outcome::Accepted
        );
    }

    /// Altitude above mean sea level `height` above home, home as the
    /// vehicle reports it (HOME_POSITION, set at arming): what a ground
    /// station adds a relative altitude to. The simulator's own home
    /// altitude would carry the first GPS fix's error into the height flown.
    pub fn above_home(&self, height: f64) -> f64 {
        let home = self.pilot.status().home.expect("home is set");
        home.position.alt_msl_m + height
    }

    pub fn takeoff(&mut self, height: f64) -> f64 {
        let alt = self.above_home(height);
        assert_eq!(
            self.request(Request::Takeoff { alt_msl_m: alt }),
            Outcome::Accepted
        );
        let t = self.run_until(120.0, |_| {}, |f| f.pilot.status().mode == Px4Mode::HOLD);
        t.expect("takeoff completes")
    }

    /// Uploads a mission (or fence) plan as a ground station does.
    pub fn upload(&mut self, items: &[MISSION_ITEM_INT_DATA], t: MavMissionType) {
        self.handle(&MavMessage::MISSION_COUNT(MISSION_COUNT_DATA {
            count: items.len() as u16,
            target_system: 1,
            target_component: 1,
            mission_type: t,
            opaque_id: 0,
        }));
        for _ in 0..items.len() + 1 {
            let mut next = None;
            let mut acked = None;
            for o in self.out.drain(..) {
                match o.message {
                    MavMessage::MISSION_REQUEST_INT(r) => next = Some(r.seq),
                    MavMessage::MISSION_ACK(a) => acked = Some(a.mavtype),
                    _ => {}
                }
            }
            if let Some(result) = acked {
                assert_eq!(result, MavMissionResult::MAV_MISSION_ACCEPTED);
                return;
            }
            let seq = next.expect("the vehicle asks for the next item");
            let mut item = items[usize::from(seq)].clone();
            item.mission_type = t;
            self.handle(&MavMessage::MISSION_ITEM_INT(item));
        }
        panic!("upload did not finish");
    }
}

/// A mission item at `at` (north, east of home, m; `None`: lat = lon = 0,
/// "where the ship is"), altitude `z` above home.
pub fn item(
    seq: u16,
    command: MavCmd,
    params: [f32; 4],
    at: Option<(f64, f64)>,
    z: f32,
) -> MISSION_ITEM_INT_DATA {
    let (x, y) = at.map_or((0, 0), |(n, e)| geo(n, e));
    MISSION_ITEM_INT_DATA {
        param1: params[0],
        param2: params[1],
        param3: params[2],
        param4: params[3],
        x,
        y,
        z,
        seq,
        command,
        target_system: 1,
        target_component: 1,
        // MAVSDK's frame for mission items (`mission_impl.cpp`).
        #[allow(deprecated)]
        frame: MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        current: u8::from(seq == 0),
        autocontinue: 1,
        mission_type: MavMissionType::MAV_MISSION_TYPE_MISSION,
    }
}

pub fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

/// Distance from `p` to the segment `a`–`b`.
pub fn to_segment(p: Vector2<f64>, a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    let ab = b - a;
    let t = ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0);
    (a + ab * t - p).norm()
}
