//! The simulated airship as a simulator peer sees it: physics, sensors and
//! failures advanced one sensor period at a time, with actuator controls in
//! and sensor frames out. No I/O: `dirigible sim` puts it behind the PX4
//! simulator link, `dirigible run` behind the embedded autopilot.

use nalgebra::Vector3;

use crate::battery::{Battery, PowerReading};
use crate::config::Scenario;
use crate::environment::geodesy::{Geodetic, LocalFrame};
use crate::environment::magnetic;
use crate::failures::Failures;
use crate::flight::Flight;
use crate::link::hil::Controls;
use crate::model::reduced::ReducedModel;
use crate::physics::kinematics;
use crate::physics::{Inputs, StepError, step};
use crate::sensors::{SensorFrame, Sensors};

/// Physics step inside a sensor period (DESIGN §5: 1 kHz).
pub const PHYSICS_DT: f64 = 0.001;

pub struct Simulator {
    /// Model, state and environment of the flight.
    pub flight: Flight,
    pub sensors: Sensors,
    pub failures: Failures,
    pub local: LocalFrame,
    /// Simulation time, µs: the clock of the sensor messages.
    pub time_us: u64,
    /// Sensor (lockstep) period, µs.
    pub period_us: u64,
    /// The pack the thrusters draw from (None: unlimited power).
    pub battery: Option<Battery>,
    /// Accelerations at the last sample (the state has not moved since
    /// until the next `advance`).
    accelerations: Option<kinematics::Accelerations>,
    /// The Earth's field at home (NED, gauss), for sensors drawn afresh.
    earth_field_ned_gauss: Vector3<f64>,
}

impl Simulator {
    /// A simulator for `reduced` flying `scenario` (start, environment,
    /// seed; its actuator schedule is unused) at `home`, with the Earth
    /// field of `decimal_year`.
    pub fn new(
        reduced: ReducedModel,
        scenario: Scenario,
        home: (f64, f64, f64),
        decimal_year: f64,
        failures: Failures,
    ) -> Result<Self, String> {
        let mut scenario = scenario;
        scenario.file.home = Some([home.0, home.1, home.2]);
        let seed = scenario.file.seed;
        let flight = Flight::new(scenario, reduced);
        let home = Geodetic::from_degrees(home.0, home.1, home.2);
        let date = magnetic::date_from_decimal_year(decimal_year)
            .ok_or(format!("no date for year {decimal_year}"))?;
        let field =
            magnetic::earth_field(&home, date).map_err(|e| format!("magnetic model: {e:?}"))?;
        let earth_field_ned_gauss = field.ned_gauss();
        let sensors = Sensors::new(&flight.model, home, earth_field_ned_gauss, seed)
            .ok_or("the model has no [sensors]: a simulator needs them")?;
        let period_us = sensors.imu_period_us();
        Ok(Self {
            flight,
            sensors,
            failures,
            local: LocalFrame::new(home),
            time_us: 0,
            period_us,
            battery: None,
            accelerations: None,
            earth_field_ned_gauss,
        })
    }

    /// Draws the sensors' noise and biases from `seed` instead of the
    /// scenario's seed, which still drives the wind: several airships in one
    /// world fly the same air with sensors of their own.
    pub fn with_sensor_seed(mut self, seed: u64) -> Self {
        if let Some(sensors) = Sensors::new(
            &self.flight.model,
            self.local.home(),
            self.earth_field_ned_gauss,
            seed,
        ) {
            self.sensors = sensors;
        }
        self
    }

    /// Powers the thrusters from `battery`: it drains with the thrust, and
    /// an empty pack stops the motors.
    pub fn with_battery(mut self, battery: Battery) -> Self {
        self.battery = Some(battery);
        self
    }

    /// The power module's reading after the last period.
    pub fn power(&self) -> Option<PowerReading> {
        self.battery.as_ref().map(Battery::reading)
    }

    /// Samples the sensors now.
    pub fn sample(&mut self) -> SensorFrame {
        let f = &mut self.flight;
        let acc = kinematics::accelerations(&f.model, &mut f.state, &f.env);
        let frame = self.sensors.sample(
            &f.model,
            &f.state,
            &acc,
            &f.env,
            &self.failures,
            self.time_us,
        );
        self.accelerations = Some(acc);
        frame
    }

    /// Advances one sensor period under `controls`: no thrust without
    /// SAFETY_ARMED (or a motor test, whose outputs are zero but the
    /// tested motor's), none from failed motors.
    pub fn advance(&mut self, controls: &Controls) -> Result<(), StepError> {
        let t = self.time_us as f64 * 1e-6;
        let mut inputs = Inputs {
            outputs: controls.outputs,
        };
        let flat = self.battery.as_ref().is_some_and(Battery::is_empty);
        for thruster in &self.flight.model.reduced.airframe.thrusters {
            if !(controls.armed || controls.motor_test)
                || flat
                || self.failures.motor_failed(thruster.channel, t)
            {
                inputs.outputs[thruster.channel] = 0.0;
            }
        }
        let steps = ((self.period_us as f64 * 1e-6) / PHYSICS_DT)
            .round()
            .max(1.0) as u64;
        let dt = self.period_us as f64 * 1e-6 / steps as f64;
        for _ in 0..steps {
            let f = &mut self.flight;
            step(&f.model, &mut f.state, &inputs, &f.env, dt)?;
        }
        // Once a period: the motors' lag (25 ms and more) keeps the thrust
        // nearly constant over 4 ms.
        if let Some(b) = &mut self.battery {
            let f = &self.flight;
            let rho = f.env.air_density(f.state.position.z);
            b.draw(
                b.power_w(&f.state.thrust, rho),
                self.period_us as f64 * 1e-6,
            );
        }
        self.time_us += self.period_us;
        self.accelerations = None;
        Ok(())
    }

    /// Specific force at the CG, body axes (the truth message's
    /// accelerations), from the accelerations of the last [`Simulator::sample`].
    pub fn specific_force(&mut self) -> Vector3<f64> {
        let f = &mut self.flight;
        let acc = self
            .accelerations
            .get_or_insert_with(|| kinematics::accelerations(&f.model, &mut f.state, &f.env));
        let s = &f.state;
        let a = acc.linear + s.rates.cross(&s.velocity);
        a - s
            .attitude
            .inverse_transform_vector(&Vector3::new(0.0, 0.0, f.env.g))
    }
}
