//! The parameter table: every parameter with its default, range, unit and
//! meaning, and the current values. The MAVLink parameter protocol and the
//! file that keeps changed values are the vehicle's (`vehicle::param_protocol`,
//! `vehicle::param_file`).
//!
//! Names follow PX4 where PX4 has the parameter, so MAVSDK (its action
//! plugin reads and writes MIS_TAKEOFF_ALT, RTL_RETURN_ALT and
//! MPC_XY_CRUISE; mission scripts often set MPC_XY_VEL_MAX as well) and
//! QGroundControl's PX4 pages work unchanged; the airship's own controller
//! settings start with `AS_`.

use std::fmt;

/// A parameter value. MAVLink 1 parameters are 32-bit; two types cover
/// everything here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Float(f32),
    Int(i32),
}

impl Value {
    fn as_f64(self) -> f64 {
        match self {
            Value::Float(v) => f64::from(v),
            Value::Int(v) => f64::from(v),
        }
    }

    /// The MAVLink name of the type (MAV_PARAM_TYPE_REAL32, _INT32).
    pub fn type_name(self) -> &'static str {
        match self {
            Value::Float(_) => "REAL32",
            Value::Int(_) => "INT32",
        }
    }
}

impl fmt::Display for Value {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            // Shortest form that reads back as the same f32.
            Value::Float(v) => write!(f, "{v:?}"),
            Value::Int(v) => write!(f, "{v}"),
        }
    }
}

/// One entry of the table.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Def {
    /// At most 16 characters (PARAM_VALUE.param_id).
    pub name: &'static str,
    pub default: Value,
    /// Inclusive range; f64 holds every i32 exactly.
    pub min: f64,
    pub max: f64,
    pub unit: &'static str,
    pub description: &'static str,
}

const fn float(
    name: &'static str,
    default: f32,
    min: f64,
    max: f64,
    unit: &'static str,
    description: &'static str,
) -> Def {
    Def {
        name,
        default: Value::Float(default),
        min,
        max,
        unit,
        description,
    }
}

const fn int(
    name: &'static str,
    default: i32,
    min: f64,
    max: f64,
    unit: &'static str,
    description: &'static str,
) -> Def {
    Def {
        name,
        default: Value::Int(default),
        min,
        max,
        unit,
        description,
    }
}

const I32_MIN: f64 = i32::MIN as f64;
const I32_MAX: f64 = i32::MAX as f64;

/// Every parameter, sorted by name (PX4 also indexes its parameters in name
/// order). Ranges and meanings of the PX4 names follow PX4's parameter
/// reference; defaults are the airship's.
#[rustfmt::skip]
pub const TABLE: &[Def] = &[
    float("AS_ALT_P", 0.3, 0.0, 10.0, "1/s", "Altitude error to climb-rate setpoint gain"),
    float("AS_CLIMB_MAX", 1.5, 0.1, 10.0, "m/s", "Largest climb rate"),
    float("AS_LAND_SPD", 0.25, 0.1, 5.0, "m/s", "Descent rate of the final landing phase (below 5 m)"),
    float("AS_SINK_MAX", 1.5, 0.1, 10.0, "m/s", "Largest descent rate"),
    float("AS_SPD_I", 0.1, 0.0, 10.0, "1/s^2", "Speed error integral to forward acceleration gain"),
    float("AS_SPD_P", 0.8, 0.0, 10.0, "1/s", "Speed error to forward acceleration gain (speed-loop bandwidth)"),
    float("AS_THR_MAX", 1.0, 0.0, 1.0, "", "Largest thrust command (fraction of full thrust)"),
    float("AS_TILT_MAX", 135.0, 0.0, 180.0, "deg", "Largest thrust-vector tilt (the servo's range limits it too)"),
    float("AS_TKO_SPD", 1.0, 0.1, 5.0, "m/s", "Climb rate during takeoff"),
    float("AS_VZ_I", 0.2, 0.0, 10.0, "1/s^2", "Climb-rate error integral to vertical acceleration gain (learns the heaviness)"),
    float("AS_VZ_P", 1.0, 0.0, 10.0, "1/s", "Climb-rate error to vertical acceleration gain (climb-loop bandwidth)"),
    float("AS_XTRACK_T", 5.0, 0.5, 60.0, "s", "Look-ahead along a leg, in seconds of flight (cross-track correction)"),
    float("AS_XY_P", 0.2, 0.0, 10.0, "1/s", "Position error to speed setpoint gain (hold, approach)"),
    float("AS_YAWR_I", 0.5, 0.0, 10.0, "1/s^2", "Yaw-rate error integral to yaw acceleration gain"),
    float("AS_YAWR_MAX", 20.0, 1.0, 180.0, "deg/s", "Largest yaw rate"),
    float("AS_YAWR_P", 4.0, 0.0, 10.0, "1/s", "Yaw-rate error to yaw acceleration gain (rate-loop bandwidth)"),
    float("AS_YAW_P", 1.0, 0.0, 10.0, "1/s", "Heading error to yaw-rate setpoint gain"),
    float("BAT1_CAPACITY", 5000.0, 1.0, 1.0e6, "mAh", "Battery capacity"),
    int("BAT1_N_CELLS", 4, 1.0, 16.0, "", "Number of cells in series"),
    // PX4's defaults are 4.05 and 3.6 V under load; these are the open-circuit
    // voltages of a full and an empty LiPo cell, as the simulator's pack has.
    float("BAT1_V_CHARGED", 4.2, 3.0, 5.0, "V", "Cell voltage when full"),
    float("BAT1_V_EMPTY", 3.5, 2.5, 4.5, "V", "Cell voltage when empty"),
    float("BAT_CRIT_THR", 0.07, 0.05, 0.5, "", "Critical battery level (fraction)"),
    float("BAT_EMERGEN_THR", 0.05, 0.03, 0.5, "", "Emergency battery level (fraction)"),
    float("BAT_LOW_THR", 0.15, 0.12, 0.5, "", "Low battery level (fraction)"),
    int("CAL_ACC0_ID", 1_310_988, I32_MIN, I32_MAX, "", "Accelerometer device id; non-zero: calibrated"),
    int("CAL_GYRO0_ID", 1_310_988, I32_MIN, I32_MAX, "", "Gyroscope device id; non-zero: calibrated"),
    int("CAL_MAG0_ID", 197_388, I32_MIN, I32_MAX, "", "Magnetometer device id; non-zero: calibrated"),
    float("COM_DISARM_LAND", 2.0, -1.0, 20.0, "s", "Disarm this long after landing; -1: never"),
    float("COM_DISARM_PRFLT", 10.0, -1.0, 300.0, "s", "Disarm this long after arming if the ship has not taken off; 0 or less: never"),
    int("COM_DL_LOSS_T", 10, 5.0, 300.0, "s", "Silence after which the data link counts as lost"),
    int("COM_LOW_BAT_ACT", 0, 0.0, 3.0, "", "Low battery action: 0 warn, 2 land, 3 return at critical, land at emergency"),
    // PX4 `commander_params.c`: the actuator and motor test interface.
    int("COM_MOT_TEST_EN", 1, 0.0, 1.0, "", "Motor test (MAV_CMD_DO_MOTOR_TEST) while disarmed: 0 refused, 1 taken"),
    int("COM_OBL_RC_ACT", 0, 0.0, 7.0, "", "Offboard loss action: 0 Position, 1 Altitude, 2 Stabilized, 3 Return, 4 Land, 5 Hold, 6 Terminate, 7 Disarm"),
    float("COM_OF_LOSS_T", 1.0, 0.0, 60.0, "s", "Silence of the offboard setpoints after which they count as lost"),
    int("COM_RCL_EXCEPT", 0, 0.0, 7.0, "", "Modes in which stick loss is ignored: bit 0 Mission, 1 Hold, 2 Offboard"),
    int("COM_RC_IN_MODE", 3, 0.0, 4.0, "", "Stick input: 0 RC only (none here), 1 joystick only, 2 either with fallback, 3 the first kept, 4 disabled"),
    float("COM_RC_LOSS_T", 0.5, 0.0, 35.0, "s", "Silence of the sticks after which they count as lost"),
    int("COM_RC_OVERRIDE", 1, 0.0, 3.0, "", "Sticks take over: bit 0 in automatic modes, bit 1 in offboard"),
    float("COM_RC_STICK_OV", 30.0, 5.0, 80.0, "%", "Stick movement (percent of full deflection per second) that takes over"),
    // PX4's default is GPS (1). The airship's is the barometer: over minutes
    // it is far steadier than GPS height, which wanders by a metre or more
    // over a minute, and a hold or a station kept is a matter of minutes;
    // GPS still corrects the barometer's slow drift (see "Height" in the
    // estimator's documentation).
    int("EKF2_HGT_REF", 0, 0.0, 1.0, "", "Height reference: 0 barometer, 1 GPS (applies at the next start)"),
    int("FLW_TGT_ALT_M", 0, 0.0, 2.0, "", "Follow-target altitude: 0 FLW_TGT_HT above home, 1 above terrain (as 0 here), 2 above the target"),
    float("FLW_TGT_DST", 8.0, 1.0, 1000.0, "m", "Distance to follow the target at"),
    float("FLW_TGT_FA", 180.0, -180.0, 180.0, "deg", "Angle from the target's course to follow at: 0 ahead, 90 right, 180 behind"),
    float("FLW_TGT_HT", 8.0, 8.0, 1000.0, "m", "Height above home (or the target) to follow at"),
    float("FLW_TGT_MAX_VEL", 5.0, 0.0, 20.0, "m/s", "Largest speed round the target when the follow angle changes"),
    float("FLW_TGT_RS", 0.1, 0.0, 1.0, "", "Smoothing of the target's reported motion: 0 none, towards 1 smoother and slower"),
    int("GF_ACTION", 2, 0.0, 5.0, "", "Geofence breach action: 0 none, 1 warn, 2 hold, 3 return, 4 terminate, 5 land"),
    float("GF_MAX_HOR_DIST", 0.0, 0.0, 1.0e5, "m", "Largest horizontal distance from home; 0: no limit"),
    float("GF_MAX_VER_DIST", 0.0, 0.0, 1.0e4, "m", "Largest height above home; 0: no limit"),
    float("IMU_GYRO_CUTOFF", 2.0, 0.0, 100.0, "Hz", "Low-pass cutoff of the gyro, velocity and attitude the loops read; 0: off"),
    float("MIS_TAKEOFF_ALT", 10.0, 0.0, 500.0, "m", "Takeoff height above home when the command leaves it open; no takeoff goes lower"),
    float("MPC_HOLD_DZ", 0.1, 0.0, 1.0, "", "Stick deadzone around the centre (position, altitude and heading hold)"),
    float("MPC_MAN_Y_MAX", 20.0, 0.0, 400.0, "deg/s", "Yaw rate at full yaw stick (AS_YAWR_MAX limits it too)"),
    float("MPC_VEL_MANUAL", 4.0, 0.5, 30.0, "m/s", "Horizontal speed at full stick in Position mode (air speed in Altitude and Stabilized)"),
    float("MPC_XY_CRUISE", 4.0, 0.5, 30.0, "m/s", "Default horizontal speed in missions and repositions"),
    float("MPC_XY_VEL_MAX", 6.0, 0.5, 30.0, "m/s", "Largest horizontal speed"),
    float("NAV_ACC_RAD", 5.0, 0.05, 200.0, "m", "Default waypoint acceptance radius"),
    int("NAV_DLL_ACT", 0, 0.0, 6.0, "", "Data link loss action: 0 none, 1 hold, 2 return, 3 land, 5 terminate, 6 lockdown"),
    float("NAV_LOITER_RAD", 25.0, 5.0, 1000.0, "m", "Default loiter radius"),
    float("NAV_MC_ALT_RAD", 3.0, 0.05, 200.0, "m", "Altitude acceptance radius of waypoints and loiters (PX4: 0.8 for multicopters, NAV_FW_ALT_RAD 10 for planes; an airship's height loop swings by a metre or two, the skyship500's with a 12 s period, and a tighter radius circles a corner until a swing falls inside)"),
    int("NAV_RCL_ACT", 2, 1.0, 6.0, "", "Stick loss action: 1 hold, 2 return, 3 land, 5 terminate, 6 lockdown"),
    float("NAV_TGT_MAX_DIST", 30_000.0, -1.0, 1.0e7, "m", "Farthest a position target (reposition, orbit centre, offboard global setpoint, mission or rally item) may be from the ship; 0 or less: no limit"),
    float("RTL_DESCEND_ALT", 10.0, 0.0, 500.0, "m", "Height above home to descend to before landing at home"),
    float("RTL_RETURN_ALT", 30.0, 0.0, 1000.0, "m", "Height above home to return at"),
    int("RTL_TYPE", 0, 0.0, 5.0, "", "Return destination: 0 and 3 the closest of home and the rally points, 1 the closest rally point (none: home), 2 and 4 home, 5 the closest rally point (none: land where it is)"),
    float("SENS_DPRES_OFF", 0.0, -1000.0, 1000.0, "Pa", "Differential pressure sensor offset"),
    int("SYS_AUTOSTART", 2507, 0.0, 9_999_999.0, "", "Airframe id; 2507 is PX4's cloudship"),
    int("SYS_FAILURE_EN", 0, 0.0, 1.0, "", "Failure injection over MAVLink (MAV_CMD_INJECT_FAILURE): 0 refused, 1 taken"),
    int("SYS_HITL", 0, -1.0, 2.0, "", "Hardware in the loop: 0 off (MAVSDK reads it)"),
];

/// Why a value was not stored.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SetError {
    #[error("unknown parameter")]
    Unknown,
    #[error("is {expected}, not {got}")]
    WrongType {
        expected: &'static str,
        got: &'static str,
    },
    #[error("value {value} is outside [{min}, {max}]")]
    OutOfRange { value: f64, min: f64, max: f64 },
    #[error("value is not a finite number")]
    NotFinite,
}

/// The current values, in table order.
#[derive(Debug, Clone, PartialEq)]
pub struct Params {
    values: Vec<Value>,
    revision: u64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            values: TABLE.iter().map(|d| d.default).collect(),
            revision: 0,
        }
    }
}

impl Params {
    pub fn count(&self) -> usize {
        self.values.len()
    }

    pub fn index_of(name: &str) -> Option<usize> {
        TABLE.binary_search_by(|d| d.name.cmp(name)).ok()
    }

    pub fn get(&self, name: &str) -> Option<Value> {
        Self::index_of(name).map(|i| self.values[i])
    }

    /// A float parameter's value. Flight code reads its parameters by name
    /// through this; a name that is not a float parameter of [`TABLE`] is a
    /// programming error.
    #[track_caller]
    pub fn float(&self, name: &str) -> f32 {
        match self.get(name) {
            Some(Value::Float(v)) => v,
            _ => panic!("{name} is not a float parameter"),
        }
    }

    /// An int parameter's value; see [`Params::float`].
    #[track_caller]
    pub fn int(&self, name: &str) -> i32 {
        match self.get(name) {
            Some(Value::Int(v)) => v,
            _ => panic!("{name} is not an int parameter"),
        }
    }

    /// Increases on every change, so a caller can tell when to save.
    pub fn revision(&self) -> u64 {
        self.revision
    }

    pub fn set(&mut self, name: &str, value: Value) -> Result<(), SetError> {
        let index = Self::index_of(name).ok_or(SetError::Unknown)?;
        let value = checked(&TABLE[index], value)?;
        if self.values[index] != value {
            self.values[index] = value;
            self.revision += 1;
        }
        Ok(())
    }

    /// The values in table order.
    pub fn values(&self) -> &[Value] {
        &self.values
    }
}

/// `value` if it has `def`'s type, is finite and is in range.
fn checked(def: &Def, value: Value) -> Result<Value, SetError> {
    if std::mem::discriminant(&value) != std::mem::discriminant(&def.default) {
        return Err(SetError::WrongType {
            expected: def.default.type_name(),
            got: value.type_name(),
        });
    }
    let v = value.as_f64();
    if !v.is_finite() {
        return Err(SetError::NotFinite);
    }
    if v < def.min || v > def.max {
        return Err(SetError::OutOfRange {
            value: v,
            min: def.min,
            max: def.max,
        });
    }
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_is_sorted_named_and_in_range() {
        assert!(
            TABLE.windows(2).all(|w| w[0].name < w[1].name),
            "sorted, no duplicates"
        );
        for def in TABLE {
            assert!(def.name.len() <= 16, "{} is longer than param_id", def.name);
            assert!(
                def.name
                    .bytes()
                    .all(|b| b.is_ascii_uppercase() || b.is_ascii_digit() || b == b'_')
            );
            assert_eq!(checked(def, def.default), Ok(def.default), "{}", def.name);
            assert!(!def.description.is_empty());
        }
        let p = Params::default();
        // The names and types MAVSDK and QGroundControl use.
        for name in [
            "MIS_TAKEOFF_ALT",
            "RTL_RETURN_ALT",
            "MPC_XY_CRUISE",
            "BAT_LOW_THR",
            "BAT_CRIT_THR",
        ] {
            p.float(name);
        }
        for name in [
            "NAV_DLL_ACT",
            "COM_DL_LOSS_T",
            "GF_ACTION",
            "CAL_GYRO0_ID",
            "SYS_HITL",
        ] {
            p.int(name);
        }
        assert_eq!(p.int("SYS_AUTOSTART"), 2507);
        assert_ne!(
            p.int("CAL_ACC0_ID"),
            0,
            "QGroundControl treats 0 as uncalibrated"
        );
    }

    #[test]
    #[should_panic(expected = "NAV_DLL_ACT is not a float parameter")]
    fn typed_accessor_rejects_the_other_type() {
        Params::default().float("NAV_DLL_ACT");
    }
}
