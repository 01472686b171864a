//! MAV_CMD_INJECT_FAILURE (MAVSDK's `failure` plugin, PX4's `failure`
//! shell command): a ground station fails a sensor or a motor of the
//! simulated airship while it flies. As in PX4 SITL the command is taken
//! only with SYS_FAILURE_EN = 1; otherwise it is DENIED, as
//! `MavlinkReceiver::handle_message_command_both` answers it. Taken, it is
//! ACCEPTED if the simulator models the failure and UNSUPPORTED if not, as
//! PX4's simulator (`SimulatorMavlink::check_failure_injections`) and
//! failure injector (`FailureInjector::update`, the motors) answer it.
//!
//! The failure is the simulator's, not the autopilot's: the services queue
//! the [`Injection`] and the daemon applies it to the vehicle's simulator
//! (`daemon::run`), from now until the unit is reported OK.
//!
//! param1 the unit (FAILURE_UNIT), param2 the type (FAILURE_TYPE), param3
//! the instance: 0 all, else the instance from 1. Each is read rounded to
//! the nearest integer, as PX4 reads them (`static_cast<int>(p + 0.5f)`).

use mavlink::dialects::common::{FailureType, FailureUnit, MavResult};

use super::status_text::StatusQueue;
use crate::autopilot::params::Params;
use crate::failures::{Injection, Mode, SensorKind, Unit};
use mavlink::dialects::common::MavSeverity;

/// The parameter that allows failure injection (PX4's, default 0).
pub const ENABLE_PARAM: &str = "SYS_FAILURE_EN";

/// Decodes and checks one MAV_CMD_INJECT_FAILURE. `motor_channels` are the
/// output channels of the airframe's motors in PX4's motor order (motor
/// instance i is the i-th); the accepted injections are appended to
/// `injections`.
pub fn command(
    params: &Params,
    motor_channels: &[usize],
    [p1, p2, p3]: [f32; 3],
    texts: &mut StatusQueue,
    injections: &mut Vec<Injection>,
) -> MavResult {
    if params.int(ENABLE_PARAM) != 1 {
        texts.push(
            MavSeverity::MAV_SEVERITY_CRITICAL,
            "Failure injection is disabled (SYS_FAILURE_EN)",
        );
        return MavResult::MAV_RESULT_DENIED;
    }
    let (Some(unit), Some(mode), Some(instance)) = (round(p1), round(p2), round(p3)) else {
        return MavResult::MAV_RESULT_DENIED;
    };
    let Some(mode) = self::mode(mode) else {
        return MavResult::MAV_RESULT_UNSUPPORTED;
    };
    let units = match self::unit(unit) {
        Some(Target::Sensor(sensor)) => match instance {
            // One of each sensor on board; PX4 counts its instances from 1.
            0 | 1 => vec![Unit::Sensor(sensor)],
            _ => {
                texts.push(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    &format!("No {} {instance} on board", sensor.name()),
                );
                return MavResult::MAV_RESULT_DENIED;
            }
        },
        Some(Target::Motor) => match usize::try_from(instance) {
            Ok(0) => motor_channels.iter().map(|&c| Unit::Motor(c)).collect(),
            Ok(i) if i <= motor_channels.len() => vec![Unit::Motor(motor_channels[i - 1])],
            _ => {
                texts.push(
                    MavSeverity::MAV_SEVERITY_CRITICAL,
                    &format!("No motor {instance} on board"),
                );
                return MavResult::MAV_RESULT_DENIED;
            }
        },
        None => return MavResult::MAV_RESULT_UNSUPPORTED,
    };
    let Some(accepted) = units
        .into_iter()
        .map(|u| Injection::new(u, mode))
        .collect::<Option<Vec<_>>>()
    else {
        return MavResult::MAV_RESULT_UNSUPPORTED;
    };
    injections.extend(accepted);
    MavResult::MAV_RESULT_ACCEPTED
}

enum Target {
    Sensor(SensorKind),
    Motor,
}

/// PX4's rounding of a command parameter to an integer.
fn round(p: f32) -> Option<i64> {
    (p.is_finite() && p.abs() < 1e9).then(|| (p + 0.5).floor() as i64)
}

fn unit(u: i64) -> Option<Target> {
    use FailureUnit::*;
    let sensor = |s| Some(Target::Sensor(s));
    match u {
        u if u == FAILURE_UNIT_SENSOR_GYRO as i64 => sensor(SensorKind::Gyro),
        u if u == FAILURE_UNIT_SENSOR_ACCEL as i64 => sensor(SensorKind::Accel),
        u if u == FAILURE_UNIT_SENSOR_MAG as i64 => sensor(SensorKind::Mag),
        u if u == FAILURE_UNIT_SENSOR_BARO as i64 => sensor(SensorKind::Baro),
        u if u == FAILURE_UNIT_SENSOR_GPS as i64 => sensor(SensorKind::Gps),
        u if u == FAILURE_UNIT_SENSOR_AIRSPEED as i64 => sensor(SensorKind::Airspeed),
        u if u == FAILURE_UNIT_SYSTEM_MOTOR as i64 => Some(Target::Motor),
        // The battery, servos, links and what the airship does not carry.
        _ => None,
    }
}

fn mode(t: i64) -> Option<Mode> {
    use FailureType::*;
    match t {
        t if t == FAILURE_TYPE_OK as i64 => Some(Mode::Ok),
        t if t == FAILURE_TYPE_OFF as i64 => Some(Mode::Off),
        t if t == FAILURE_TYPE_STUCK as i64 => Some(Mode::Stuck),
        t if t == FAILURE_TYPE_WRONG as i64 => Some(Mode::Wrong),
        // GARBAGE, SLOW, DELAYED, INTERMITTENT, DRIFT: not modelled, as in
        // PX4's SITL.
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::params::Value;
    use FailureType::*;
    use FailureUnit::*;
    use MavResult::*;

    fn inject(
        params: &Params,
        unit: FailureUnit,
        t: FailureType,
        instance: f32,
    ) -> (MavResult, Vec<Injection>) {
        let mut texts = StatusQueue::default();
        let mut out = Vec::new();
        let r = command(
            params,
            &[0, 1, 3],
            [unit as u32 as f32, t as u32 as f32, instance],
            &mut texts,
            &mut out,
        );
        (r, out)
    }

    #[test]
    fn denied_unless_enabled_then_accepted_as_modelled() {
        let mut params = Params::default();
        assert_eq!(params.int(ENABLE_PARAM), 0, "PX4's default");
        assert_eq!(
            inject(&params, FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OFF, 0.0),
            (MAV_RESULT_DENIED, vec![])
        );
        params.set(ENABLE_PARAM, Value::Int(1)).unwrap();
        let gps = Unit::Sensor(SensorKind::Gps);
        assert_eq!(
            inject(&params, FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OFF, 0.0),
            (
                MAV_RESULT_ACCEPTED,
                vec![Injection {
                    unit: gps,
                    mode: Mode::Off
                }]
            )
        );
        assert_eq!(
            inject(&params, FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_OK, 1.0),
            (
                MAV_RESULT_ACCEPTED,
                vec![Injection {
                    unit: gps,
                    mode: Mode::Ok
                }]
            )
        );
        // Motor 3 is the third motor's channel; 0 is every motor.
        let (r, out) = inject(&params, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF, 3.0);
        assert_eq!((r, out[0].unit), (MAV_RESULT_ACCEPTED, Unit::Motor(3)));
        let (_, all) = inject(&params, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF, 0.0);
        assert_eq!(all.len(), 3);
        assert_eq!(
            inject(&params, FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_OFF, 4.0).0,
            MAV_RESULT_DENIED
        );
        assert_eq!(
            inject(&params, FAILURE_UNIT_SENSOR_MAG, FAILURE_TYPE_STUCK, 2.0).0,
            MAV_RESULT_DENIED
        );
        // Not modelled: UNSUPPORTED, nothing queued.
        for (unit, t) in [
            (FAILURE_UNIT_SENSOR_ACCEL, FAILURE_TYPE_OFF),
            (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_WRONG),
            (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_GARBAGE),
            (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_INTERMITTENT),
            (FAILURE_UNIT_SYSTEM_BATTERY, FAILURE_TYPE_OFF),
            (FAILURE_UNIT_SENSOR_OPTICAL_FLOW, FAILURE_TYPE_OFF),
            (FAILURE_UNIT_SYSTEM_MOTOR, FAILURE_TYPE_WRONG),
        ] {
            assert_eq!(
                inject(&params, unit, t, 0.0),
                (MAV_RESULT_UNSUPPORTED, vec![]),
                "{unit:?} {t:?}"
            );
        }
        for (unit, t) in [
            (FAILURE_UNIT_SENSOR_GYRO, FAILURE_TYPE_STUCK),
            (FAILURE_UNIT_SENSOR_AIRSPEED, FAILURE_TYPE_WRONG),
            (FAILURE_UNIT_SENSOR_AIRSPEED, FAILURE_TYPE_OFF),
            (FAILURE_UNIT_SENSOR_BARO, FAILURE_TYPE_OFF),
            (FAILURE_UNIT_SENSOR_GPS, FAILURE_TYPE_WRONG),
        ] {
            assert_eq!(
                inject(&params, unit, t, 0.0).0,
                MAV_RESULT_ACCEPTED,
                "{unit:?} {t:?}"
            );
        }
    }
}
