//! Failure injection: GPS loss, a sensor stuck at its last value, off or
//! measuring wrongly, a motor failed — each over a time window, from the
//! command line (`--fail gps-loss@30..60`, `--fail stuck:baro@20`,
//! `--fail off:mag@10`, `--fail wrong:gps@10`, `--fail motor:1@45`), from a
//! scenario file (`[[failure]]` tables of the same meaning), or while
//! flying, from a ground station's MAV_CMD_INJECT_FAILURE ([`Injection`]:
//! from now until the unit is reported OK again).
//!
//! The failures are the simulator's state, never the autopilot's: the
//! autopilot only sees what the failed sensors send it.

use serde::Deserialize;

/// Which sensor a failure hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SensorKind {
    /// Accelerometer and gyroscope together.
    Imu,
    Accel,
    Gyro,
    Mag,
    Baro,
    Gps,
    Airspeed,
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Failure {
    /// The receiver loses its fix.
    GpsLoss {
        start_s: f64,
        #[serde(default)]
        end_s: Option<f64>,
    },
    /// The sensor repeats its last sample.
    Stuck {
        sensor: SensorKind,
        start_s: f64,
        #[serde(default)]
        end_s: Option<f64>,
    },
    /// The sensor sends nothing (the magnetometer, barometer and pitot); the
    /// GPS receiver reports that it has no GPS (fix type 0), as in a loss.
    Off {
        sensor: SensorKind,
        start_s: f64,
        #[serde(default)]
        end_s: Option<f64>,
    },
    /// The sensor measures consistently wrong, as PX4's SITL makes it
    /// (`SimulatorMavlink::handle_message_hil_gps`, `update_sensors`): the
    /// GPS 1° north and east and 100 m up, its velocity off by (+5, −8,
    /// +2) m/s; the pitot blocked, its pressure ramped down to 30 % over 1 s.
    Wrong {
        sensor: SensorKind,
        start_s: f64,
        #[serde(default)]
        end_s: Option<f64>,
    },
    /// The motor on this output channel gives no thrust.
    Motor {
        channel: usize,
        start_s: f64,
        #[serde(default)]
        end_s: Option<f64>,
    },
}

impl Failure {
    fn window(&self) -> (f64, Option<f64>) {
        match *self {
            Failure::GpsLoss { start_s, end_s }
            | Failure::Stuck { start_s, end_s, .. }
            | Failure::Off { start_s, end_s, .. }
            | Failure::Wrong { start_s, end_s, .. }
            | Failure::Motor { start_s, end_s, .. } => (start_s, end_s),
        }
    }

    fn end_mut(&mut self) -> &mut Option<f64> {
        match self {
            Failure::GpsLoss { end_s, .. }
            | Failure::Stuck { end_s, .. }
            | Failure::Off { end_s, .. }
            | Failure::Wrong { end_s, .. }
            | Failure::Motor { end_s, .. } => end_s,
        }
    }

    /// Whether this failure hits `unit` (a GPS loss is the GPS's).
    fn hits(&self, unit: Unit) -> bool {
        match (self, unit) {
            (Failure::GpsLoss { .. }, Unit::Sensor(SensorKind::Gps)) => true,
            (
                Failure::Stuck { sensor, .. }
                | Failure::Off { sensor, .. }
                | Failure::Wrong { sensor, .. },
                Unit::Sensor(s),
            ) => *sensor == s,
            (Failure::Motor { channel, .. }, Unit::Motor(c)) => *channel == c,
            _ => false,
        }
    }

    /// Whether the failure is on at time `t`.
    pub fn active(&self, t: f64) -> bool {
        let (start, end) = self.window();
        t >= start && end.is_none_or(|e| t < e)
    }

    /// Parses `gps-loss@30`, `gps-loss@30..60`, `stuck:imu@20..25`, `motor:1@45`.
    pub fn parse(s: &str) -> Result<Self, String> {
        let (what, when) = s
            .split_once('@')
            .ok_or(format!("`{s}`: expected WHAT@START[..END]"))?;
        let (start, end) = match when.split_once("..") {
            Some((a, b)) => (a, Some(b)),
            None => (when, None),
        };
        let time = |t: &str| -> Result<f64, String> {
            t.trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or(format!("`{s}`: `{t}` is not a time in seconds"))
        };
        let (start_s, end_s) = (time(start)?, end.map(time).transpose()?);
        if end_s.is_some_and(|e| e <= start_s) {
            return Err(format!("`{s}`: the end comes before the start"));
        }
        let sensor = |name: &str, kinds: &[SensorKind]| {
            kinds
                .iter()
                .copied()
                .find(|k| k.name() == name)
                .ok_or_else(|| {
                    let names = kinds.iter().map(|k| k.name()).collect::<Vec<_>>();
                    format!("`{s}`: no sensor `{name}` ({})", names.join(", "))
                })
        };
        match what.split_once(':') {
            None if what == "gps-loss" => Ok(Failure::GpsLoss { start_s, end_s }),
            Some(("stuck", name)) => Ok(Failure::Stuck {
                sensor: sensor(name, &SensorKind::ALL)?,
                start_s,
                end_s,
            }),
            Some(("off", name)) => Ok(Failure::Off {
                sensor: sensor(name, &SensorKind::CAN_BE_OFF)?,
                start_s,
                end_s,
            }),
            Some(("wrong", name)) => Ok(Failure::Wrong {
                sensor: sensor(name, &SensorKind::CAN_BE_WRONG)?,
                start_s,
                end_s,
            }),
            Some(("motor", ch)) => {
                let channel = ch
                    .parse::<usize>()
                    .ok()
                    .filter(|c| *c < 16)
                    .ok_or(format!("`{s}`: `{ch}` is not an output channel 0–15"))?;
                Ok(Failure::Motor {
                    channel,
                    start_s,
                    end_s,
                })
            }
            _ => Err(format!(
                "`{s}`: expected gps-loss, stuck:SENSOR, off:SENSOR, wrong:SENSOR or motor:CHANNEL"
            )),
        }
    }
}

impl SensorKind {
    pub const ALL: [SensorKind; 7] = [
        SensorKind::Imu,
        SensorKind::Accel,
        SensorKind::Gyro,
        SensorKind::Mag,
        SensorKind::Baro,
        SensorKind::Gps,
        SensorKind::Airspeed,
    ];
    /// The sensors that can be switched off: not the IMU, whose samples
    /// carry the lockstep clock of the simulator protocol (every HIL_SENSOR
    /// is an IMU sample).
    pub const CAN_BE_OFF: [SensorKind; 4] = [
        SensorKind::Mag,
        SensorKind::Baro,
        SensorKind::Gps,
        SensorKind::Airspeed,
    ];
    /// The sensors PX4's SITL knows how to make wrong.
    pub const CAN_BE_WRONG: [SensorKind; 2] = [SensorKind::Gps, SensorKind::Airspeed];

    pub fn name(self) -> &'static str {
        match self {
            SensorKind::Imu => "imu",
            SensorKind::Accel => "accel",
            SensorKind::Gyro => "gyro",
            SensorKind::Mag => "mag",
            SensorKind::Baro => "baro",
            SensorKind::Gps => "gps",
            SensorKind::Airspeed => "airspeed",
        }
    }
}

/// What a failure injected while flying hits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    Sensor(SensorKind),
    /// The motor on this output channel.
    Motor(usize),
}

/// How it fails (MAVLink's FAILURE_TYPE, those the simulator models).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Works again: the failures of the unit end.
    Ok,
    Off,
    Stuck,
    Wrong,
}

/// A failure injected at a moment, active until the unit is reported OK
/// (or fails otherwise: a new mode replaces the old, as in PX4's SITL,
/// where a sensor stuck is no longer off).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Injection {
    pub unit: Unit,
    pub mode: Mode,
}

impl Injection {
    /// The injection if the simulator models it: motors go off, sensors
    /// stuck, off ([`SensorKind::CAN_BE_OFF`]) or wrong
    /// ([`SensorKind::CAN_BE_WRONG`]); every unit can be OK.
    pub fn new(unit: Unit, mode: Mode) -> Option<Self> {
        let modelled = match (unit, mode) {
            (_, Mode::Ok) => true,
            (Unit::Motor(_), m) => m == Mode::Off,
            (Unit::Sensor(_), Mode::Stuck) => true,
            (Unit::Sensor(s), Mode::Off) => SensorKind::CAN_BE_OFF.contains(&s),
            (Unit::Sensor(s), Mode::Wrong) => SensorKind::CAN_BE_WRONG.contains(&s),
        };
        modelled.then_some(Injection { unit, mode })
    }
}

/// A set of failures.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Failures(pub Vec<Failure>);

impl Failures {
    /// Applies `injection` at time `t`: the unit's active failures end
    /// now, and a failure of another mode starts now, open-ended.
    pub fn inject(&mut self, injection: Injection, t: f64) {
        for f in &mut self.0 {
            if f.hits(injection.unit) && f.active(t) {
                *f.end_mut() = Some(t);
            }
        }
        let (start_s, end_s) = (t, None);
        let failure = match (injection.unit, injection.mode) {
            (_, Mode::Ok) => return,
            (Unit::Motor(channel), _) => Failure::Motor {
                channel,
                start_s,
                end_s,
            },
            (Unit::Sensor(sensor), Mode::Off) => Failure::Off {
                sensor,
                start_s,
                end_s,
            },
            (Unit::Sensor(sensor), Mode::Stuck) => Failure::Stuck {
                sensor,
                start_s,
                end_s,
            },
            (Unit::Sensor(sensor), Mode::Wrong) => Failure::Wrong {
                sensor,
                start_s,
                end_s,
            },
        };
        self.0.push(failure);
    }

    /// The receiver has no fix: lost, or off.
    pub fn gps_lost(&self, t: f64) -> bool {
        self.0.iter().any(|f| {
            matches!(
                f,
                Failure::GpsLoss { .. }
                    | Failure::Off {
                        sensor: SensorKind::Gps,
                        ..
                    }
            ) && f.active(t)
        })
    }

    /// Whether `sensor` repeats its last sample; the IMU's stuck is its
    /// accelerometer's and its gyroscope's.
    pub fn stuck(&self, sensor: SensorKind, t: f64) -> bool {
        let hits = |s: SensorKind| {
            s == sensor
                || (s == SensorKind::Imu && matches!(sensor, SensorKind::Accel | SensorKind::Gyro))
        };
        self.0
            .iter()
            .any(|f| matches!(f, Failure::Stuck { sensor: s, .. } if hits(*s)) && f.active(t))
    }

    /// Whether `sensor` is off.
    pub fn off(&self, sensor: SensorKind, t: f64) -> bool {
        self.0
            .iter()
            .any(|f| matches!(f, Failure::Off { sensor: s, .. } if *s == sensor) && f.active(t))
    }

    /// Since when `sensor` has been measuring wrongly, if it is.
    pub fn wrong_since(&self, sensor: SensorKind, t: f64) -> Option<f64> {
        self.0
            .iter()
            .filter(|f| {
                matches!(f, Failure::Wrong { sensor: s, .. } if *s == sensor) && f.active(t)
            })
            .map(|f| f.window().0)
            .reduce(f64::min)
    }

    pub fn motor_failed(&self, channel: usize, t: f64) -> bool {
        self.0
            .iter()
            .any(|f| matches!(f, Failure::Motor { channel: c, .. } if *c == channel) && f.active(t))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_command_line_forms() {
        assert_eq!(
            Failure::parse("gps-loss@30").unwrap(),
            Failure::GpsLoss {
                start_s: 30.0,
                end_s: None
            }
        );
        assert_eq!(
            Failure::parse("stuck:baro@20..25.5").unwrap(),
            Failure::Stuck {
                sensor: SensorKind::Baro,
                start_s: 20.0,
                end_s: Some(25.5)
            }
        );
        assert_eq!(
            Failure::parse("motor:1@45").unwrap(),
            Failure::Motor {
                channel: 1,
                start_s: 45.0,
                end_s: None
            }
        );
        assert_eq!(
            Failure::parse("off:mag@3").unwrap(),
            Failure::Off {
                sensor: SensorKind::Mag,
                start_s: 3.0,
                end_s: None
            }
        );
        assert!(matches!(
            Failure::parse("wrong:gps@3..4"),
            Ok(Failure::Wrong {
                sensor: SensorKind::Gps,
                ..
            })
        ));
        for bad in [
            "gps-loss",
            "stuck:radar@1",
            "off:imu@1",
            "wrong:baro@1",
            "motor:99@1",
            "gps-loss@5..2",
            "gps-loss@x",
        ] {
            assert!(Failure::parse(bad).is_err(), "{bad}");
        }
        let f = Failures(vec![Failure::parse("gps-loss@10..20").unwrap()]);
        assert!(!f.gps_lost(9.9) && f.gps_lost(10.0) && !f.gps_lost(20.0));
        let imu = Failures(vec![Failure::parse("stuck:imu@1").unwrap()]);
        assert!(imu.stuck(SensorKind::Accel, 1.0) && imu.stuck(SensorKind::Gyro, 1.0));
        assert!(!imu.stuck(SensorKind::Mag, 1.0));
    }

    #[test]
    fn injections_last_from_now_until_the_unit_is_ok() {
        let gps = Unit::Sensor(SensorKind::Gps);
        let inject = |unit, mode| Injection::new(unit, mode).unwrap();
        // A scheduled loss, a later one, and an injection in between.
        let mut f = Failures(vec![
            Failure::parse("gps-loss@1..2").unwrap(),
            Failure::parse("gps-loss@50").unwrap(),
        ]);
        f.inject(inject(gps, Mode::Off), 10.0);
        assert!(!f.gps_lost(9.99) && f.gps_lost(10.0) && f.gps_lost(30.0));
        assert!(f.off(SensorKind::Gps, 10.0));
        // Stuck replaces off.
        f.inject(inject(gps, Mode::Stuck), 20.0);
        assert!(!f.gps_lost(20.0) && f.stuck(SensorKind::Gps, 20.0));
        f.inject(inject(gps, Mode::Ok), 30.0);
        assert!(!f.stuck(SensorKind::Gps, 30.0) && f.stuck(SensorKind::Gps, 29.9));
        assert!(f.gps_lost(1.5) && f.gps_lost(50.0), "the schedule stays");

        f.inject(
            inject(Unit::Sensor(SensorKind::Airspeed), Mode::Wrong),
            40.0,
        );
        assert_eq!(f.wrong_since(SensorKind::Airspeed, 41.0), Some(40.0));
        assert_eq!(f.wrong_since(SensorKind::Gps, 41.0), None);

        f.inject(inject(Unit::Motor(3), Mode::Off), 60.0);
        assert!(f.motor_failed(3, 60.0) && !f.motor_failed(0, 60.0));
        f.inject(inject(Unit::Motor(3), Mode::Ok), 61.0);
        assert!(!f.motor_failed(3, 61.0));

        // What the simulator does not model.
        assert_eq!(
            Injection::new(Unit::Sensor(SensorKind::Accel), Mode::Off),
            None
        );
        assert_eq!(
            Injection::new(Unit::Sensor(SensorKind::Baro), Mode::Wrong),
            None
        );
        assert_eq!(Injection::new(Unit::Motor(0), Mode::Stuck), None);
        assert!(Injection::new(Unit::Sensor(SensorKind::Accel), Mode::Ok).is_some());
    }
}
