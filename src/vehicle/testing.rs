//! Helpers for the vehicle services' unit tests: a commander that records
//! what it is asked, the usual peers, a flying vehicle, and a harness that
//! drives the [`Services`] as the daemon does.

use std::time::Duration;

use mavlink::Message;
use mavlink::dialects::common::{
    COMMAND_ACK_DATA, COMMAND_INT_DATA, COMMAND_LONG_DATA, MavCmd, MavFrame, MavMessage, MavResult,
    MavSeverity, STATUSTEXT_DATA,
};

use super::telemetry::StreamProfile;
use super::{Identity, Outgoing, Route, Sender, Services};
use crate::autopilot::input::Input;
use crate::autopilot::params::Params;
use crate::autopilot::{
    Commander, GeoPoint, GlobalPosition, Health, Home, ImuView, LandedState, LocalPosition,
    Outcome, Px4Mode, Request, Sensor, VehicleStatus,
};

/// A commander that records what it is asked and gives one answer.
pub struct FakeCommander {
    pub requests: Vec<Request>,
    pub answer: Outcome,
    pub inputs: Vec<(Duration, Input)>,
}

impl FakeCommander {
    pub fn answering(answer: Outcome) -> Self {
        FakeCommander {
            requests: Vec::new(),
            answer,
            inputs: Vec::new(),
        }
    }

    pub fn accepting() -> Self {
        Self::answering(Outcome::Accepted)
    }
}

impl Commander for FakeCommander {
    fn request(&mut self, request: Request) -> Outcome {
        self.requests.push(request);
        self.answer.clone()
    }

    fn input(&mut self, link_now: Duration, input: Input) {
        self.inputs.push((link_now, input));
    }
}

/// QGroundControl on link 0 and MAVSDK on link 1, with their usual ids.
pub const GCS: Sender = Sender {
    link: 0,
    system_id: 255,
    component_id: 190,
};
pub const API: Sender = Sender {
    link: 1,
    system_id: 245,
    component_id: 190,
};

pub const HOME: GeoPoint = GeoPoint {
    lat_deg: 47.397742,
    lon_deg: 8.545594,
    alt_msl_m: 488.0,
};

/// A vehicle 20 m above home with every sensor healthy.
pub fn flying() -> VehicleStatus {
    VehicleStatus {
        armed: true,
        mode: Px4Mode::MISSION,
        landed: LandedState::InAir,
        global: Some(GlobalPosition {
            lat_deg: HOME.lat_deg + 1e-4,
            lon_deg: HOME.lon_deg,
            alt_msl_m: HOME.alt_msl_m + 20.0,
            alt_rel_m: 20.0,
            velocity_ned: [3.0, 4.0, -0.5],
        }),
        local: Some(LocalPosition {
            position_ned: [11.1, 0.0, -20.0],
            velocity_ned: [3.0, 4.0, -0.5],
        }),
        home: Some(Home {
            position: HOME,
            local_ned: [0.0; 3],
        }),
        health: Health {
            gyro: Sensor::OK,
            accel: Sensor::OK,
            mag: Sensor::OK,
            abs_pressure: Sensor::OK,
            diff_pressure: Sensor::OK,
            gps: Sensor::OK,
            ahrs: Sensor::OK,
            prearm_ok: true,
        },
        imu: ImuView {
            accel: [0.0, 0.0, -9.81],
            accel_us: Some(0),
            gyro_us: Some(0),
            ..ImuView::default()
        },
        ..VehicleStatus::default()
    }
}

pub const MS: Duration = Duration::from_millis(1);
pub const NAN: f32 = f32::NAN;

/// The services of a GCS link (0) and an API link (1) around a vehicle
/// whose status a test sets.
pub struct Harness {
    pub services: Services,
    pub vehicle: VehicleStatus,
    pub commander: FakeCommander,
    pub now: Duration,
}

impl Harness {
    pub fn new() -> Self {
        Self::with(Params::default(), Vec::new())
    }

    /// With these parameters and motors (their output channels, motor 1
    /// first).
    pub fn with(params: Params, motors: Vec<usize>) -> Self {
        Harness {
            services: Services::new(
                Identity::default(),
                &[StreamProfile::Normal, StreamProfile::Onboard],
                params,
            )
            .with_motors(motors),
            vehicle: flying(),
            commander: FakeCommander::accepting(),
            now: Duration::ZERO,
        }
    }

    pub fn send(&mut self, from: Sender, message: MavMessage) -> Vec<Outgoing> {
        let mut out = Vec::new();
        self.services.handle(
            self.now,
            from,
            &message,
            &self.vehicle,
            &mut self.commander,
            &mut out,
        );
        out
    }

    pub fn tick(&mut self) -> Vec<Outgoing> {
        let mut out = Vec::new();
        self.services.tick(self.now, &self.vehicle, &mut out);
        out
    }

    /// Ticks every millisecond for `duration`; every message sent.
    pub fn run(&mut self, duration: Duration) -> Vec<Outgoing> {
        let end = self.now + duration;
        let mut all = Vec::new();
        while self.now < end {
            all.extend(self.tick());
            self.now += MS;
        }
        all
    }

    pub fn long(&mut self, from: Sender, command: MavCmd, p: [f32; 7]) -> Vec<Outgoing> {
        self.send(from, long(command, p))
    }

    /// The result of a command from the GCS.
    pub fn result(&mut self, command: MavCmd, p: [f32; 7]) -> MavResult {
        let out = self.long(GCS, command, p);
        only_ack(&out).result
    }
}

pub fn long(command: MavCmd, p: [f32; 7]) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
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
    })
}

pub fn int(command: MavCmd, frame: MavFrame, p: [f32; 4], x: i32, y: i32, z: f32) -> MavMessage {
    MavMessage::COMMAND_INT(COMMAND_INT_DATA {
        param1: p[0],
        param2: p[1],
        param3: p[2],
        param4: p[3],
        x,
        y,
        z,
        command,
        target_system: 1,
        target_component: 1,
        frame,
        current: 0,
        autocontinue: 0,
    })
}

pub fn only_ack(out: &[Outgoing]) -> COMMAND_ACK_DATA {
    let acks: Vec<_> = out
        .iter()
        .filter_map(|o| match &o.message {
            MavMessage::COMMAND_ACK(a) => Some(a.clone()),
            _ => None,
        })
        .collect();
    assert_eq!(acks.len(), 1, "{out:?}");
    acks[0].clone()
}

pub fn count(out: &[Outgoing], link: usize, id: u32) -> usize {
    out.iter()
        .filter(|o| o.route == Route::Link(link) && o.message.message_id() == id)
        .count()
}

pub fn first(out: &[Outgoing], id: u32) -> &MavMessage {
    &out.iter()
        .find(|o| o.message.message_id() == id)
        .unwrap_or_else(|| panic!("no message {id} in {out:?}"))
        .message
}

pub fn texts(out: &[Outgoing]) -> Vec<(Route, MavSeverity, String)> {
    out.iter()
        .filter_map(|o| match &o.message {
            MavMessage::STATUSTEXT(STATUSTEXT_DATA { severity, text, .. }) => {
                Some((o.route, *severity, text.to_str().unwrap().to_string()))
            }
            _ => None,
        })
        .collect()
}
