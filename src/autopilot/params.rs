//! Parameters: the table, the MAVLink parameter protocol and persistence.
//!
//! Protocol (mavlink-devguide `en/services/parameter.md`, PX4
//! `src/modules/mavlink/mavlink_parameters.cpp`):
//! - PARAM_REQUEST_LIST streams every PARAM_VALUE with its index and the
//!   count, a few per tick; a repeated request starts the list again.
//! - PARAM_REQUEST_READ by index (>= 0) or by name (index -1).
//! - PARAM_SET checks the type and the range; the vehicle answers with the
//!   parameter's PARAM_VALUE either way: the new value on success, the
//!   unchanged one on failure (plus a STATUSTEXT saying why), which is how
//!   the sender learns the outcome.
//!
//! Values travel in the float `param_value` field. INT32 parameters are
//! sent "bytewise": the int's four bytes reinterpreted as a float, which is
//! what PX4 does (`param_get` copies the int into the float field) and what
//! MAVSDK expects of any autopilot but ArduPilot (`mavlink_parameter_client.cpp`
//! calls `set_from_mavlink_param_value_bytewise`, `param_value.cpp`).
//! AUTOPILOT_VERSION advertises MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE.
//!
//! Names follow PX4 where PX4 has the parameter, so MAVSDK (its action
//! plugin reads and writes MIS_TAKEOFF_ALT, RTL_RETURN_ALT and
//! MPC_XY_CRUISE; mission scripts often set MPC_XY_VEL_MAX as well) and
//! QGroundControl's PX4 pages work unchanged; the airship's own controller
//! settings start with `AS_`.

use std::fmt;
use std::io::{self, Write};
use std::path::Path;

use mavlink::dialects::common::{MavMessage, MavParamType, MavSeverity, PARAM_VALUE_DATA};
use toml::Value as TomlValue;

use super::{Identity, Outgoing, Route, Sender, push_status};
use crate::config::{ConfigError, Source};

/// A parameter value. MAVLink 1 parameters are 32-bit; two types cover
/// everything here.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Value {
    Float(f32),
    Int(i32),
}

impl Value {
    fn mav_type(self) -> MavParamType {
        match self {
            Value::Float(_) => MavParamType::MAV_PARAM_TYPE_REAL32,
            Value::Int(_) => MavParamType::MAV_PARAM_TYPE_INT32,
        }
    }

    /// The wire form in PARAM_VALUE.param_value (bytewise for ints).
    fn encode(self) -> f32 {
        match self {
            Value::Float(v) => v,
            Value::Int(v) => f32::from_bits(v as u32),
        }
    }

    fn as_f64(self) -> f64 {
        match self {
            Value::Float(v) => f64::from(v),
            Value::Int(v) => f64::from(v),
        }
    }

    fn type_name(self) -> &'static str {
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
    int("COM_DL_LOSS_T", 10, 5.0, 300.0, "s", "Silence after which the data link counts as lost"),
    int("COM_LOW_BAT_ACT", 0, 0.0, 3.0, "", "Low battery action: 0 warn, 2 land, 3 return at critical, land at emergency"),
    // PX4's default is GPS (1). The airship's is the barometer: over minutes
    // it is far steadier than GPS height, which wanders by a metre or more
    // over a minute, and a hold or a station kept is a matter of minutes;
    // GPS still corrects the barometer's slow drift (see "Height" in the
    // estimator's documentation).
    int("EKF2_HGT_REF", 0, 0.0, 1.0, "", "Height reference: 0 barometer, 1 GPS (applies at the next start)"),
    int("GF_ACTION", 2, 0.0, 5.0, "", "Geofence breach action: 0 none, 1 warn, 2 hold, 3 return, 4 terminate, 5 land"),
    float("GF_MAX_HOR_DIST", 0.0, 0.0, 1.0e5, "m", "Largest horizontal distance from home; 0: no limit"),
    float("GF_MAX_VER_DIST", 0.0, 0.0, 1.0e4, "m", "Largest height above home; 0: no limit"),
    float("IMU_GYRO_CUTOFF", 2.0, 0.0, 100.0, "Hz", "Low-pass cutoff of the gyro, velocity and attitude the loops read; 0: off"),
    float("MIS_TAKEOFF_ALT", 10.0, 0.0, 500.0, "m", "Takeoff height above home when the command leaves it open"),
    float("MPC_XY_CRUISE", 4.0, 0.5, 30.0, "m/s", "Default horizontal speed in missions and repositions"),
    float("MPC_XY_VEL_MAX", 6.0, 0.5, 30.0, "m/s", "Largest horizontal speed"),
    float("NAV_ACC_RAD", 5.0, 0.05, 200.0, "m", "Default waypoint acceptance radius"),
    int("NAV_DLL_ACT", 0, 0.0, 6.0, "", "Data link loss action: 0 none, 1 hold, 2 return, 3 land, 5 terminate, 6 lockdown"),
    float("NAV_LOITER_RAD", 25.0, 5.0, 1000.0, "m", "Default loiter radius"),
    float("RTL_DESCEND_ALT", 10.0, 0.0, 500.0, "m", "Height above home to descend to before landing at home"),
    float("RTL_RETURN_ALT", 30.0, 0.0, 1000.0, "m", "Height above home to return at"),
    float("SENS_DPRES_OFF", 0.0, -1000.0, 1000.0, "Pa", "Differential pressure sensor offset"),
    int("SYS_AUTOSTART", 2507, 0.0, 9_999_999.0, "", "Airframe id; 2507 is PX4's cloudship"),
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

    /// Loads the values a file sets over the defaults. A missing file is no
    /// error (nothing was changed yet). Any problem (TOML syntax, an unknown
    /// name, a wrong type, a value out of range) is reported with the file,
    /// line, name and value, and nothing is applied: the caller keeps what
    /// it had and the file is left as it is for the user to fix.
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        if !path.exists() {
            return Ok(Self::default());
        }
        Self::parse(&Source::read(path)?)
    }

    fn parse(source: &Source) -> Result<Self, ConfigError> {
        let table: toml::Table = source.text.parse().map_err(|e: toml::de::Error| {
            let line = e.span().map(|s| source.line_of(s.start));
            ConfigError::new(&source.path, line, "", e.message().trim().to_string())
        })?;
        let mut params = Self::default();
        for (name, toml_value) in &table {
            let Some(index) = Self::index_of(name) else {
                return Err(source.error(name, "unknown parameter"));
            };
            let def = &TABLE[index];
            let value = match (def.default, toml_value) {
                (Value::Float(_), TomlValue::Float(v)) => Value::Float(*v as f32),
                (Value::Float(_), TomlValue::Integer(v)) => Value::Float(*v as f32),
                (Value::Int(_), TomlValue::Integer(v)) => match i32::try_from(*v) {
                    Ok(v) => Value::Int(v),
                    Err(_) => {
                        return Err(source.error(
                            name,
                            format!("value {v} is outside [{}, {}]", def.min, def.max),
                        ));
                    }
                },
                (default, other) => {
                    return Err(
                        source.error(name, format!("value {other} is not a{}", article(default)))
                    );
                }
            };
            params.values[index] =
                checked(def, value).map_err(|e| source.error(name, e.to_string()))?;
        }
        Ok(params)
    }

    /// Writes the values that differ from the defaults, one `NAME = value`
    /// line each. The file is written beside its final name and renamed
    /// over it, so a crash mid-write never leaves a truncated file.
    pub fn save(&self, path: &Path) -> io::Result<()> {
        let mut text = String::from(
            "# dirigible parameters that differ from their defaults (MAVLink PARAM_SET)\n",
        );
        for (def, value) in TABLE.iter().zip(&self.values) {
            if *value != def.default {
                text.push_str(&format!("{} = {value}\n", def.name));
            }
        }
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = Path::new(&tmp);
        let mut file = std::fs::File::create(tmp)?;
        file.write_all(text.as_bytes())?;
        file.sync_all()?;
        std::fs::rename(tmp, path)
    }

    fn value_message(&self, index: usize) -> MavMessage {
        let value = self.values[index];
        MavMessage::PARAM_VALUE(PARAM_VALUE_DATA {
            param_value: value.encode(),
            param_count: self.count() as u16,
            param_index: index as u16,
            param_id: TABLE[index].name.into(),
            param_type: value.mav_type(),
        })
    }
}

fn article(value: Value) -> &'static str {
    match value {
        Value::Float(_) => " number",
        Value::Int(_) => "n integer",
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

/// How many PARAM_VALUEs a list request sends per tick: a list of a few
/// dozen goes out over a handful of ticks instead of one burst (PX4 sends
/// up to 5 per iteration of its MAVLink loop on UDP).
const LIST_PER_TICK: usize = 8;

/// The parameter protocol on every link, over one [`Params`].
#[derive(Debug)]
pub struct ParamServer {
    identity: Identity,
    params: Params,
    /// Per link: the next index of a PARAM_REQUEST_LIST being answered.
    lists: Vec<Option<usize>>,
}

impl ParamServer {
    pub fn new(identity: Identity, links: usize, params: Params) -> Self {
        ParamServer {
            identity,
            params,
            lists: vec![None; links],
        }
    }

    pub fn params(&self) -> &Params {
        &self.params
    }

    /// Handles the parameter messages; false for any other message.
    pub fn handle(&mut self, from: Sender, message: &MavMessage, out: &mut Vec<Outgoing>) -> bool {
        match message {
            MavMessage::PARAM_REQUEST_LIST(m) => {
                if self.identity.addressed(m.target_system, m.target_component)
                    && let Some(list) = self.lists.get_mut(from.link)
                {
                    *list = Some(0);
                }
            }
            MavMessage::PARAM_REQUEST_READ(m) => {
                if self.identity.addressed(m.target_system, m.target_component) {
                    self.read(from, m.param_index, &name_of(&m.param_id), out);
                }
            }
            MavMessage::PARAM_SET(m) => {
                if self.identity.addressed(m.target_system, m.target_component) {
                    self.set(
                        from,
                        &name_of(&m.param_id),
                        m.param_value,
                        m.param_type,
                        out,
                    );
                }
            }
            _ => return false,
        }
        true
    }

    /// Sends the next part of any list being answered.
    pub fn tick(&mut self, out: &mut Vec<Outgoing>) {
        for (link, list) in self.lists.iter_mut().enumerate() {
            let Some(next) = *list else { continue };
            let end = (next + LIST_PER_TICK).min(self.params.count());
            for index in next..end {
                out.push(Outgoing::to(link, self.params.value_message(index)));
            }
            *list = (end < self.params.count()).then_some(end);
        }
    }

    fn read(&self, from: Sender, index: i16, name: &str, out: &mut Vec<Outgoing>) {
        let found = match usize::try_from(index) {
            Ok(i) => (i < self.params.count()).then_some(i),
            // Index -1: look the name up. PX4 answers an unknown name with
            // silence, which is how the requester learns it does not exist.
            Err(_) => Params::index_of(name),
        };
        match found {
            Some(i) => out.push(Outgoing::to(from.link, self.params.value_message(i))),
            None if index >= 0 => {
                push_status(
                    out,
                    Route::Link(from.link),
                    MavSeverity::MAV_SEVERITY_INFO,
                    &format!("[pm] unknown param index: {index}"),
                );
            }
            None => {}
        }
    }

    fn set(
        &mut self,
        from: Sender,
        name: &str,
        wire: f32,
        wire_type: MavParamType,
        out: &mut Vec<Outgoing>,
    ) {
        let Some(index) = Params::index_of(name) else {
            // As PX4: nothing to echo, so say so.
            push_status(
                out,
                Route::Link(from.link),
                MavSeverity::MAV_SEVERITY_INFO,
                &format!("[pm] unknown param: {name}"),
            );
            return;
        };
        let result = match wire_type {
            MavParamType::MAV_PARAM_TYPE_REAL32 => self.params.set(name, Value::Float(wire)),
            MavParamType::MAV_PARAM_TYPE_INT32 => {
                self.params.set(name, Value::Int(wire.to_bits() as i32))
            }
            other => Err(SetError::WrongType {
                expected: self.params.values[index].type_name(),
                got: type_label(other),
            }),
        };
        match result {
            // A change reaches every ground station, as PX4 announces
            // changed parameters on all its links.
            Ok(()) => out.push(Outgoing::all(self.params.value_message(index))),
            Err(e) => {
                out.push(Outgoing::to(from.link, self.params.value_message(index)));
                push_status(
                    out,
                    Route::Link(from.link),
                    MavSeverity::MAV_SEVERITY_WARNING,
                    &format!("{name} not set: {e}"),
                );
            }
        }
    }
}

fn type_label(t: MavParamType) -> &'static str {
    match t {
        MavParamType::MAV_PARAM_TYPE_UINT8 => "UINT8",
        MavParamType::MAV_PARAM_TYPE_INT8 => "INT8",
        MavParamType::MAV_PARAM_TYPE_UINT16 => "UINT16",
        MavParamType::MAV_PARAM_TYPE_INT16 => "INT16",
        MavParamType::MAV_PARAM_TYPE_UINT32 => "UINT32",
        MavParamType::MAV_PARAM_TYPE_INT32 => "INT32",
        MavParamType::MAV_PARAM_TYPE_UINT64 => "UINT64",
        MavParamType::MAV_PARAM_TYPE_INT64 => "INT64",
        MavParamType::MAV_PARAM_TYPE_REAL32 => "REAL32",
        MavParamType::MAV_PARAM_TYPE_REAL64 => "REAL64",
    }
}

/// A param_id as a name: up to the first NUL, all 16 bytes if none.
fn name_of(id: &[u8; 16]) -> String {
    let end = id.iter().position(|&b| b == 0).unwrap_or(id.len());
    String::from_utf8_lossy(&id[..end]).into_owned()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::autopilot::testing::{API, GCS};
    use crate::autopilot::{Outgoing, Route};
    use mavlink::dialects::common::{
        PARAM_REQUEST_LIST_DATA, PARAM_REQUEST_READ_DATA, PARAM_SET_DATA,
    };

    fn server() -> ParamServer {
        ParamServer::new(Identity::default(), 2, Params::default())
    }

    fn values(out: &[Outgoing]) -> Vec<(Route, PARAM_VALUE_DATA)> {
        out.iter()
            .filter_map(|o| match &o.message {
                MavMessage::PARAM_VALUE(v) => Some((o.route, v.clone())),
                _ => None,
            })
            .collect()
    }

    /// The single PARAM_VALUE in `out`.
    fn one(out: &[Outgoing]) -> (Route, PARAM_VALUE_DATA) {
        let mut v = values(out);
        assert_eq!(v.len(), 1, "{out:?}");
        v.remove(0)
    }

    /// The STATUSTEXTs in `out`, chunks joined.
    fn texts(out: &[Outgoing]) -> Vec<String> {
        let mut texts: Vec<String> = Vec::new();
        for o in out {
            if let MavMessage::STATUSTEXT(s) = &o.message {
                let part = s.text.to_str().unwrap();
                match texts.last_mut() {
                    Some(last) if s.id != 0 && s.chunk_seq > 0 => last.push_str(part),
                    _ => texts.push(part.to_string()),
                }
            }
        }
        texts
    }

    fn set(name: &str, value: f32, param_type: MavParamType) -> MavMessage {
        MavMessage::PARAM_SET(PARAM_SET_DATA {
            param_value: value,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
            param_type,
        })
    }

    fn read(name: &str, index: i16) -> MavMessage {
        MavMessage::PARAM_REQUEST_READ(PARAM_REQUEST_READ_DATA {
            param_index: index,
            target_system: 1,
            target_component: 1,
            param_id: name.into(),
        })
    }

    fn list(target_system: u8) -> MavMessage {
        MavMessage::PARAM_REQUEST_LIST(PARAM_REQUEST_LIST_DATA {
            target_system,
            target_component: 0,
        })
    }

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

    #[test]
    fn list_is_paced_over_ticks_and_restarts_on_repeat() {
        let mut s = server();
        let mut out = Vec::new();
        assert!(s.handle(API, &list(1), &mut out));
        assert!(out.is_empty(), "values go out with the ticks");
        let n = TABLE.len();
        let mut per_tick = Vec::new();
        let mut all = Vec::new();
        for _ in 0..3 {
            s.tick(&mut out);
            per_tick.push(out.len());
            all.append(&mut out);
        }
        // A repeated request starts again from index 0.
        s.handle(API, &list(1), &mut out);
        loop {
            s.tick(&mut out);
            if out.is_empty() {
                break;
            }
            per_tick.push(out.len());
            all.append(&mut out);
        }
        assert!(per_tick.iter().all(|&k| k <= LIST_PER_TICK));
        let got = values(&all);
        assert_eq!(got.len(), 3 * LIST_PER_TICK + n);
        let restarted = &got[3 * LIST_PER_TICK..];
        for (i, (route, v)) in restarted.iter().enumerate() {
            assert_eq!(*route, Route::Link(1));
            assert_eq!((v.param_index as usize, v.param_count as usize), (i, n));
            assert_eq!(name_of(&v.param_id), TABLE[i].name);
        }
        // Addressed to another system: ignored.
        s.handle(GCS, &list(7), &mut out);
        s.tick(&mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn int_values_travel_bytewise() {
        let mut s = server();
        let mut out = Vec::new();
        s.handle(GCS, &read("SYS_AUTOSTART", -1), &mut out);
        let (route, v) = one(&out);
        assert_eq!(route, Route::Link(0));
        assert_eq!(v.param_type, MavParamType::MAV_PARAM_TYPE_INT32);
        // The int's bytes in the float field, not 2507.0.
        assert_eq!(v.param_value.to_bits(), 2507);
        assert_ne!(v.param_value, 2507.0);

        out.clear();
        s.handle(
            GCS,
            &set(
                "NAV_DLL_ACT",
                f32::from_bits(2),
                MavParamType::MAV_PARAM_TYPE_INT32,
            ),
            &mut out,
        );
        assert_eq!(s.params().int("NAV_DLL_ACT"), 2);
        let (route, v) = one(&out);
        assert_eq!(route, Route::All, "a change reaches every link");
        assert_eq!(v.param_value.to_bits(), 2);
    }

    #[test]
    fn read_by_index_and_unknown_reads() {
        let mut s = server();
        let mut out = Vec::new();
        let i = Params::index_of("MIS_TAKEOFF_ALT").unwrap();
        s.handle(API, &read("", i as i16), &mut out);
        let (_, v) = one(&out);
        assert_eq!(
            (v.param_value, v.param_type),
            (10.0, MavParamType::MAV_PARAM_TYPE_REAL32)
        );
        assert_eq!(name_of(&v.param_id), "MIS_TAKEOFF_ALT");

        out.clear();
        s.handle(API, &read("NO_SUCH_PARAM", -1), &mut out);
        assert!(out.is_empty(), "PX4 stays silent on unknown names");
        s.handle(API, &read("", 999), &mut out);
        assert!(values(&out).is_empty());
        assert_eq!(texts(&out), ["[pm] unknown param index: 999"]);
    }

    #[test]
    fn set_checks_type_and_range_and_echoes_the_unchanged_value() {
        let mut s = server();
        let mut out = Vec::new();
        use MavParamType::{MAV_PARAM_TYPE_INT32 as INT32, MAV_PARAM_TYPE_REAL32 as REAL32};
        #[rustfmt::skip]
        let cases = [
            // A REAL32 for an INT32 parameter: 2.0 is not bytewise 2.
            (set("NAV_DLL_ACT", 2.0, REAL32), "NAV_DLL_ACT not set: is INT32, not REAL32"),
            (set("NAV_DLL_ACT", f32::from_bits(2), MavParamType::MAV_PARAM_TYPE_UINT8), "NAV_DLL_ACT not set: is INT32, not UINT8"),
            (set("MIS_TAKEOFF_ALT", f32::from_bits(5), INT32), "MIS_TAKEOFF_ALT not set: is REAL32, not INT32"),
            (set("MIS_TAKEOFF_ALT", 1000.0, REAL32), "MIS_TAKEOFF_ALT not set: value 1000 is outside [0, 500]"),
            (set("MIS_TAKEOFF_ALT", f32::NAN, REAL32), "MIS_TAKEOFF_ALT not set: value is not a finite number"),
            (set("NAV_DLL_ACT", f32::from_bits(9), INT32), "NAV_DLL_ACT not set: value 9 is outside [0, 6]"),
        ];
        for (message, text) in cases {
            out.clear();
            s.handle(GCS, &message, &mut out);
            let (route, v) = one(&out);
            assert_eq!(route, Route::Link(0), "a refusal goes to the sender only");
            let name = name_of(&v.param_id);
            assert_eq!(
                Some(v.param_value.to_bits()),
                Params::default().get(&name).map(|d| d.encode().to_bits())
            );
            assert_eq!(texts(&out), [text]);
        }
        assert_eq!(s.params(), &Params::default());
        assert_eq!(s.params().revision(), 0);

        out.clear();
        s.handle(
            GCS,
            &set("NO_SUCH_PARAM", 1.0, MavParamType::MAV_PARAM_TYPE_REAL32),
            &mut out,
        );
        assert_eq!(texts(&out), ["[pm] unknown param: NO_SUCH_PARAM"]);
        assert!(values(&out).is_empty());

        s.handle(
            GCS,
            &set("MIS_TAKEOFF_ALT", 25.0, MavParamType::MAV_PARAM_TYPE_REAL32),
            &mut out,
        );
        assert_eq!(s.params().float("MIS_TAKEOFF_ALT"), 25.0);
        assert_eq!(s.params().revision(), 1);
        // Setting the same value again is no change.
        s.handle(
            GCS,
            &set("MIS_TAKEOFF_ALT", 25.0, MavParamType::MAV_PARAM_TYPE_REAL32),
            &mut out,
        );
        assert_eq!(s.params().revision(), 1);
    }

    #[test]
    fn param_ids_end_at_the_nul_or_fill_16_bytes() {
        assert_eq!(name_of(b"ABCDEFGHIJKLMNOP"), "ABCDEFGHIJKLMNOP");
        let mut id = [0u8; 16];
        id[..7].copy_from_slice(b"GF_MODE");
        assert_eq!(name_of(&id), "GF_MODE");
    }

    #[test]
    fn save_and_load_keep_the_changed_values_only() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("cloudship.params.toml");
        assert_eq!(
            Params::load(&path).unwrap(),
            Params::default(),
            "no file yet"
        );

        let mut p = Params::default();
        p.set("MIS_TAKEOFF_ALT", Value::Float(0.1)).unwrap();
        p.set("NAV_DLL_ACT", Value::Int(2)).unwrap();
        p.set("AS_YAW_P", Value::Float(1.0)).unwrap(); // the default: not written
        p.save(&path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let lines: Vec<&str> = text.lines().filter(|l| !l.starts_with('#')).collect();
        assert_eq!(lines, ["MIS_TAKEOFF_ALT = 0.1", "NAV_DLL_ACT = 2"]);
        let loaded = Params::load(&path).unwrap();
        assert_eq!(
            loaded.float("MIS_TAKEOFF_ALT"),
            0.1f32,
            "f32 survives the text"
        );
        assert_eq!(loaded.int("NAV_DLL_ACT"), 2);
        assert_eq!(loaded.values, p.values);
        assert!(!dir.path().join("cloudship.params.toml.tmp").exists());
    }

    #[test]
    fn a_malformed_file_names_file_line_and_value_and_changes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        let cases = [
            (
                "MIS_TAKEOFF_ALT = 5.0\nNO_SUCH = 1\n",
                2,
                "NO_SUCH",
                "unknown parameter",
            ),
            (
                "# comment\nNAV_DLL_ACT = 2.5\n",
                2,
                "NAV_DLL_ACT",
                "value 2.5 is not an integer",
            ),
            (
                "\n\nRTL_RETURN_ALT = \"high\"\n",
                3,
                "RTL_RETURN_ALT",
                "value \"high\" is not a number",
            ),
            (
                "MIS_TAKEOFF_ALT = 900\n",
                1,
                "MIS_TAKEOFF_ALT",
                "value 900 is outside [0, 500]",
            ),
            (
                "COM_DL_LOSS_T = 9999999999\n",
                1,
                "COM_DL_LOSS_T",
                "value 9999999999 is outside [5, 300]",
            ),
        ];
        for (text, line, field, message) in cases {
            std::fs::write(&path, text).unwrap();
            let e = Params::load(&path).unwrap_err();
            assert_eq!(
                (e.file.as_path(), e.line, e.field.as_str()),
                (path.as_path(), Some(line), field),
                "{text}"
            );
            assert_eq!(e.message, message);
            assert!(
                e.to_string()
                    .starts_with(&format!("{}:{line}: ", path.display()))
            );
            assert_eq!(
                std::fs::read_to_string(&path).unwrap(),
                text,
                "the file is left for the user"
            );
        }
        std::fs::write(&path, "MIS_TAKEOFF_ALT = = 3\n").unwrap();
        let e = Params::load(&path).unwrap_err();
        assert_eq!(e.line, Some(1), "{e}");
    }
}
