//! Mission, fence and rally items as MAVLink carries them
//! (MISSION_ITEM_INT, or the legacy MISSION_ITEM) and the checks each must
//! pass before it is stored: the commands each plan type takes, frames,
//! coordinates and parameters, each refusal with its MAV_MISSION_RESULT
//! and a reason for the STATUSTEXT.
// Input from files and the network reaches this module: no unwrap, expect,
// panic or unchecked indexing outside its tests (issue 18).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::indexing_slicing,
        clippy::panic
    )
)]
// MISSION_ITEM and the `_INT` frames are deprecated in the MAVLink
// definitions, but ground stations still send them.
#![allow(deprecated)]

use mavlink::dialects::common::{
    MISSION_ITEM_DATA, MISSION_ITEM_INT_DATA, MavCmd, MavFrame, MavMissionResult, MavMissionType,
};

use super::reach::Reach;
use crate::autopilot::GeoPoint;
use crate::autopilot::plan::{ItemFrame, MissionItem, PlanType};

/// The plan type of a MAVLink mission type; `None` for MAV_MISSION_TYPE_ALL.
pub fn plan_type(t: MavMissionType) -> Option<PlanType> {
    match t {
        MavMissionType::MAV_MISSION_TYPE_MISSION => Some(PlanType::Mission),
        MavMissionType::MAV_MISSION_TYPE_FENCE => Some(PlanType::Fence),
        MavMissionType::MAV_MISSION_TYPE_RALLY => Some(PlanType::Rally),
        MavMissionType::MAV_MISSION_TYPE_ALL => None,
    }
}

pub fn mission_type(plan: PlanType) -> MavMissionType {
    match plan {
        PlanType::Mission => MavMissionType::MAV_MISSION_TYPE_MISSION,
        PlanType::Fence => MavMissionType::MAV_MISSION_TYPE_FENCE,
        PlanType::Rally => MavMissionType::MAV_MISSION_TYPE_RALLY,
    }
}

/// The frame a stored item is sent back in by MISSION_ITEM_INT.
pub fn int_frame(frame: ItemFrame) -> MavFrame {
    match frame {
        ItemFrame::Global => MavFrame::MAV_FRAME_GLOBAL_INT,
        ItemFrame::GlobalRelativeAlt => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        ItemFrame::Mission => MavFrame::MAV_FRAME_MISSION,
    }
}

/// The frame a stored item is sent back in by the legacy MISSION_ITEM.
pub fn float_frame(frame: ItemFrame) -> MavFrame {
    match frame {
        ItemFrame::Global => MavFrame::MAV_FRAME_GLOBAL,
        ItemFrame::GlobalRelativeAlt => MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT,
        ItemFrame::Mission => MavFrame::MAV_FRAME_MISSION,
    }
}

/// How an item's position must be given.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Class {
    /// A place to fly to or a fence or rally point: a global frame.
    Positional,
    /// Position fields are unused.
    Plain,
    /// DO_SET_HOME: a position unless param1 says "use the current one".
    SetHome,
}

/// The commands each plan type takes; others are MAV_MISSION_UNSUPPORTED.
fn class(plan: PlanType, command: MavCmd) -> Option<Class> {
    use MavCmd::*;
    match (plan, command) {
        (
            PlanType::Mission,
            MAV_CMD_NAV_WAYPOINT
            | MAV_CMD_NAV_LOITER_UNLIM
            | MAV_CMD_NAV_LOITER_TURNS
            | MAV_CMD_NAV_LOITER_TIME
            | MAV_CMD_NAV_LOITER_TO_ALT
            | MAV_CMD_NAV_LAND
            | MAV_CMD_NAV_TAKEOFF,
        ) => Some(Class::Positional),
        (
            PlanType::Mission,
            MAV_CMD_NAV_RETURN_TO_LAUNCH
            | MAV_CMD_NAV_DELAY
            | MAV_CMD_DO_JUMP
            | MAV_CMD_DO_CHANGE_SPEED
            // The start of a landing sequence: a marker passed at once, where
            // MAV_CMD_DO_LAND_START jumps to (PX4 ignores its position too).
            | MAV_CMD_DO_LAND_START
            // Payload items: MAVSDK adds them whenever a mission item sets
            // a gimbal angle or a camera action (`mission_impl.cpp`,
            // `convert_to_int_items`). The airship carries neither, so
            // guidance passes over them, as PX4 does without the payload.
            | MAV_CMD_DO_MOUNT_CONTROL
            | MAV_CMD_DO_MOUNT_CONFIGURE
            | MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW
            | MAV_CMD_DO_GIMBAL_MANAGER_CONFIGURE
            | MAV_CMD_IMAGE_START_CAPTURE
            | MAV_CMD_IMAGE_STOP_CAPTURE
            | MAV_CMD_VIDEO_START_CAPTURE
            | MAV_CMD_VIDEO_STOP_CAPTURE
            | MAV_CMD_DO_SET_CAM_TRIGG_DIST,
        ) => Some(Class::Plain),
        (PlanType::Mission, MAV_CMD_DO_SET_HOME) => Some(Class::SetHome),
        (
            PlanType::Fence,
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION
            | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        )
        | (PlanType::Rally, MAV_CMD_NAV_RALLY_POINT) => Some(Class::Positional),
        // Stored, one per fence, and not flown to: PX4 keeps it too and a
        // breach's GF_ACTION 3 returns home (MAVProxy's fence files begin
        // with one).
        (PlanType::Fence, MAV_CMD_NAV_FENCE_RETURN_POINT) => Some(Class::Positional),
        _ => None,
    }
}

/// x and y as a received item carries them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Xy {
    /// MISSION_ITEM_INT: degE7 in the global frames (PX4 reads them so
    /// whatever the frame, `parse_mavlink_mission_item`).
    Int(i32, i32),
    /// MISSION_ITEM: degrees in the global frames.
    Float(f32, f32),
}

/// A received MISSION_ITEM_INT or MISSION_ITEM.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Incoming {
    pub seq: u16,
    pub frame: MavFrame,
    pub command: MavCmd,
    pub current: bool,
    pub autocontinue: bool,
    pub params: [f32; 4],
    pub xy: Xy,
    pub z: f32,
    pub mission_type: MavMissionType,
}

impl Incoming {
    pub fn from_int(m: &MISSION_ITEM_INT_DATA) -> Self {
        Incoming {
            seq: m.seq,
            frame: m.frame,
            command: m.command,
            current: m.current != 0,
            autocontinue: m.autocontinue != 0,
            params: [m.param1, m.param2, m.param3, m.param4],
            xy: Xy::Int(m.x, m.y),
            z: m.z,
            mission_type: m.mission_type,
        }
    }

    pub fn from_float(m: &MISSION_ITEM_DATA) -> Self {
        Incoming {
            seq: m.seq,
            frame: m.frame,
            command: m.command,
            current: m.current != 0,
            autocontinue: m.autocontinue != 0,
            params: [m.param1, m.param2, m.param3, m.param4],
            xy: Xy::Float(m.x, m.y),
            z: m.z,
            mission_type: m.mission_type,
        }
    }
}

/// Why an item was refused: the MISSION_ACK result and a STATUSTEXT.
#[derive(Debug, Clone, PartialEq)]
pub struct Rejection {
    pub result: MavMissionResult,
    pub reason: String,
}

fn reject(result: MavMissionResult, reason: String) -> Result<(), Rejection> {
    Err(Rejection { result, reason })
}

fn whole(v: f32) -> bool {
    v.is_finite() && v.fract() == 0.0
}

fn non_negative(v: f32) -> bool {
    v.is_finite() && v >= 0.0
}

fn positive(v: f32) -> bool {
    v.is_finite() && v > 0.0
}

const LAT_E7_MAX: i64 = 900_000_000;
const LON_E7_MAX: i64 = 1_800_000_000;
/// The largest altitude (m, either sign, AMSL or above home) an item may
/// give: the Kármán line. Nothing flies by buoyancy near it; a larger value
/// is a corrupted or made-up field (−1e38), not a plan.
pub const MAX_ALTITUDE_M: f32 = 100_000.0;

/// Whether a degE7 coordinate lies within ±`max`, compared in i64 so that
/// i32::MIN (whose absolute value does not fit an i32) is no exception.
fn within(v: i32, max: i64) -> bool {
    i64::from(v).abs() <= max
}

/// A parameter that is either a number or NaN ("unset, use the default",
/// which MAVSDK sends for yaw); infinity is neither.
fn number_or_unset(v: f32) -> bool {
    v.is_finite() || v.is_nan()
}

/// Checks item `seq` of a `count`-item plan and converts it to a stored item.
pub fn validate(plan: PlanType, count: u16, item: &Incoming) -> Result<MissionItem, Rejection> {
    use MavCmd::*;
    use MavMissionResult::*;
    let what = |detail: String| described(item.seq, item.command, &detail);
    let Some(class) = class(plan, item.command) else {
        return Err(Rejection {
            result: MAV_MISSION_UNSUPPORTED,
            reason: what(format!("not supported in a {plan:?} plan")),
        });
    };
    let int = matches!(item.xy, Xy::Int(..));
    let frame = match item.frame {
        MavFrame::MAV_FRAME_GLOBAL => ItemFrame::Global,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT => ItemFrame::GlobalRelativeAlt,
        MavFrame::MAV_FRAME_GLOBAL_INT if int => ItemFrame::Global,
        MavFrame::MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if int => ItemFrame::GlobalRelativeAlt,
        MavFrame::MAV_FRAME_MISSION => ItemFrame::Mission,
        other => {
            return Err(Rejection {
                result: MAV_MISSION_UNSUPPORTED_FRAME,
                reason: what(format!("frame {other:?} is not supported")),
            });
        }
    };
    let p = item.params;
    if let Some(i) = (0..4).find(|&i| !p.get(i).copied().is_some_and(number_or_unset)) {
        let result = [
            MAV_MISSION_INVALID_PARAM1,
            MAV_MISSION_INVALID_PARAM2,
            MAV_MISSION_INVALID_PARAM3,
            MAV_MISSION_INVALID_PARAM4,
        ];
        return Err(Rejection {
            result: result.get(i).copied().unwrap_or(MAV_MISSION_INVALID),
            reason: what(format!("param{} is infinite", i + 1)),
        });
    }
    let needs_position = match class {
        Class::Positional => true,
        Class::Plain => false,
        Class::SetHome => p[0] == 0.0,
    };
    if needs_position && frame == ItemFrame::Mission && class == Class::Positional {
        return Err(Rejection {
            result: MAV_MISSION_UNSUPPORTED_FRAME,
            reason: what("needs a global frame".into()),
        });
    }
    // Float positions become degE7 only once they are known to be on the
    // globe (a float cast saturates; a huge value must not pass as ±214°).
    let (x, y) = match (item.xy, frame) {
        (Xy::Int(x, y), _) => (x, y),
        (Xy::Float(lat, lon), ItemFrame::Global | ItemFrame::GlobalRelativeAlt) => (
            (f64::from(lat) * 1e7).round() as i32,
            (f64::from(lon) * 1e7).round() as i32,
        ),
        (Xy::Float(x, y), ItemFrame::Mission) => (x.round() as i32, y.round() as i32),
    };
    if let Xy::Float(fx, fy) = item.xy
        && (fx.is_infinite() || fy.is_infinite())
    {
        let (result, which) = if fx.is_infinite() {
            (MAV_MISSION_INVALID_PARAM5_X, "x")
        } else {
            (MAV_MISSION_INVALID_PARAM6_Y, "y")
        };
        reject(result, what(format!("{which} is infinite")))?;
    }
    if needs_position {
        let (lat_ok, lon_ok) = match item.xy {
            Xy::Float(lat, lon) if frame != ItemFrame::Mission => (
                lat.is_finite() && lat.abs() <= 90.0,
                lon.is_finite() && lon.abs() <= 180.0,
            ),
            _ => (within(x, LAT_E7_MAX), within(y, LON_E7_MAX)),
        };
        if !lat_ok {
            reject(
                MAV_MISSION_INVALID_PARAM5_X,
                what("latitude out of range".into()),
            )?;
        }
        if !lon_ok {
            reject(
                MAV_MISSION_INVALID_PARAM6_Y,
                what("longitude out of range".into()),
            )?;
        }
        // A landing's altitude is where the ground is, which the vehicle
        // finds for itself; every other position needs one.
        if !item.z.is_finite() && item.command != MAV_CMD_NAV_LAND {
            reject(
                MAV_MISSION_INVALID_PARAM7,
                what("altitude is not a number".into()),
            )?;
        }
    }
    // NaN z is "unset" (a landing's ground, DO_SET_HOME's current place);
    // anything else must be a sane altitude or parameter.
    if !(item.z.is_nan() || item.z.abs() <= MAX_ALTITUDE_M) {
        reject(
            MAV_MISSION_INVALID_PARAM7,
            what(format!(
                "altitude {} m is beyond ±{MAX_ALTITUDE_M} m",
                item.z
            )),
        )?;
    }
    match item.command {
        MAV_CMD_NAV_WAYPOINT => {
            // NaN: "use the default" (MAVSDK sends it for the yaw).
            if p[0] < 0.0 {
                reject(
                    MAV_MISSION_INVALID_PARAM1,
                    what(format!("hold time {} is negative", p[0])),
                )?;
            }
            if p[1] < 0.0 {
                reject(
                    MAV_MISSION_INVALID_PARAM2,
                    what(format!("acceptance radius {} is negative", p[1])),
                )?;
            }
        }
        MAV_CMD_NAV_LOITER_TIME if !non_negative(p[0]) => {
            reject(
                MAV_MISSION_INVALID_PARAM1,
                what(format!("loiter time {} is not a duration", p[0])),
            )?;
        }
        MAV_CMD_NAV_LOITER_TURNS if !positive(p[0]) => {
            reject(MAV_MISSION_INVALID_PARAM1, what(format!("{} turns", p[0])))?;
        }
        // param1 -1 means "wait for a time of day", which needs a wall
        // clock the simulation does not have.
        MAV_CMD_NAV_DELAY if !non_negative(p[0]) => {
            reject(
                MAV_MISSION_INVALID_PARAM1,
                what(format!("delay {} s is not a duration", p[0])),
            )?;
        }
        MAV_CMD_DO_JUMP => {
            if !(whole(p[0])
                && p[0] >= 0.0
                && p[0] < f32::from(count)
                && p[0] != f32::from(item.seq))
            {
                reject(
                    MAV_MISSION_INVALID_PARAM1,
                    what(format!(
                        "jump target {} is not another item of {count}",
                        p[0]
                    )),
                )?;
            }
            if !(whole(p[1]) && p[1] >= 0.0) {
                reject(
                    MAV_MISSION_INVALID_PARAM2,
                    what(format!("repeat count {} is not a count", p[1])),
                )?;
            }
        }
        MAV_CMD_DO_CHANGE_SPEED => {
            if !(whole(p[0]) && (0.0..=3.0).contains(&p[0])) {
                reject(
                    MAV_MISSION_INVALID_PARAM1,
                    what(format!("speed type {} is not 0 to 3", p[0])),
                )?;
            }
            // -1: no change, -2: back to the default (MAV_CMD_DO_CHANGE_SPEED).
            if !(non_negative(p[1]) || p[1] == -1.0 || p[1] == -2.0) {
                reject(
                    MAV_MISSION_INVALID_PARAM2,
                    what(format!("speed {} is not a speed", p[1])),
                )?;
            }
        }
        MAV_CMD_DO_SET_HOME if p[0] != 0.0 && p[0] != 1.0 => {
            reject(
                MAV_MISSION_INVALID_PARAM1,
                what(format!(
                    "param1 {} is neither 0 (given position) nor 1 (current)",
                    p[0]
                )),
            )?;
        }
        MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
            if !(whole(p[0]) && p[0] >= 3.0 && p[0] <= f32::from(count)) =>
        {
            reject(
                MAV_MISSION_INVALID_PARAM1,
                what(format!("a polygon of {} vertices in {count} items", p[0])),
            )?;
        }
        // A radius of 0 is accepted and ignored (see [`empty_circles`]):
        // MAVSDK's geofence plugin sends one whenever its caller has no
        // circle, and refusing it would refuse the polygons with it.
        MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            if !non_negative(p[0]) =>
        {
            reject(
                MAV_MISSION_INVALID_PARAM1,
                what(format!(
                    "circle radius {} is negative or not a number",
                    p[0]
                )),
            )?;
        }
        _ => {}
    }
    Ok(MissionItem {
        command: item.command,
        frame,
        autocontinue: item.autocontinue,
        params: p,
        x,
        y,
        z: item.z,
    })
}

/// The fence circles of no radius in `items`, by sequence number: accepted,
/// stored (so that a download returns what was uploaded) and ignored by the
/// fence, with a STATUSTEXT saying so.
pub fn empty_circles(plan: PlanType, items: &[MissionItem]) -> Vec<u16> {
    use MavCmd::*;
    if plan != PlanType::Fence {
        return Vec::new();
    }
    items
        .iter()
        .enumerate()
        .filter(|(_, item)| {
            matches!(
                item.command,
                MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
            ) && item.params[0] == 0.0
        })
        .map(|(seq, _)| seq as u16)
        .collect()
}

/// A refusal's words: the item, its command, what is wrong.
fn described(seq: u16, command: MavCmd, detail: &str) -> String {
    let name = format!("{command:?}");
    format!(
        "Item {seq} ({}): {detail}",
        name.trim_start_matches("MAV_CMD_")
    )
}

/// A mission or rally item's position must be within NAV_TGT_MAX_DIST of
/// the ship ([`Reach`]): MAV_MISSION_DENIED otherwise. A fence is no
/// target, and 0°, 0° in a mission means "here" (guidance flies it so).
pub fn check_reach(
    plan: PlanType,
    seq: u16,
    item: &MissionItem,
    reach: &Reach,
) -> Result<(), Rejection> {
    let target = plan != PlanType::Fence
        && class(plan, item.command) == Some(Class::Positional)
        && item.frame != ItemFrame::Mission
        && (item.x, item.y) != (0, 0);
    if !target {
        return Ok(());
    }
    let position = GeoPoint {
        lat_deg: item.lat_deg(),
        lon_deg: item.lon_deg(),
        alt_msl_m: f64::from(item.z),
    };
    reach.check(&position).map_err(|e| Rejection {
        result: MavMissionResult::MAV_MISSION_DENIED,
        reason: described(seq, item.command, &e),
    })
}

/// Checks what no single item shows, once a plan's items are all in: every
/// fence polygon is a run of exactly as many vertices of one kind as each
/// of them declares (param1). PX4 drops a polygon that declares more
/// vertices than follow when it loads the fence (`Geofence::_updateFence`);
/// here the upload is refused instead, so the ground station learns it.
pub fn check_plan(plan: PlanType, items: &[MissionItem]) -> Result<(), Rejection> {
    use MavCmd::*;
    if plan != PlanType::Fence {
        return Ok(());
    }
    // MAVLink: "There can only be one fence return point."
    if let Some(second) = items
        .iter()
        .enumerate()
        .filter(|(_, item)| item.command == MAV_CMD_NAV_FENCE_RETURN_POINT)
        .nth(1)
    {
        return Err(Rejection {
            result: MavMissionResult::MAV_MISSION_INVALID,
            reason: described(
                second.0 as u16,
                MAV_CMD_NAV_FENCE_RETURN_POINT,
                "a second fence return point",
            ),
        });
    }
    let mut i = 0;
    while let Some(first) = items.get(i) {
        let vertex = matches!(
            first.command,
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION
        );
        if !vertex {
            i += 1;
            continue;
        }
        // `validate` made param1 a whole number in [3, count].
        let declared = first.params[0] as usize;
        let run = items
            .iter()
            .skip(i)
            .take(declared)
            .take_while(|v| v.command == first.command && v.params[0] == first.params[0])
            .count();
        if run < declared {
            return Err(Rejection {
                result: MavMissionResult::MAV_MISSION_INVALID_PARAM1,
                reason: described(
                    i as u16,
                    first.command,
                    &format!("the polygon declares {declared} vertices, {run} follow"),
                ),
            });
        }
        i += declared;
    }
    Ok(())
}
