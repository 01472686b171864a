//! Geofence: the limits GF_MAX_HOR_DIST and GF_MAX_VER_DIST around home and
//! the uploaded fence plan's polygons and circles (MAVLink mission protocol,
//! MAV_MISSION_TYPE_FENCE: consecutive NAV_FENCE_POLYGON_VERTEX_* items with
//! the vertex count in param1 form one polygon; NAV_FENCE_CIRCLE_* has its
//! radius in param1). The ship breaches an inclusion zone by leaving it and
//! an exclusion zone by entering it, as PX4's `Geofence::isInsidePolygonOrCircle`
//! reads them.

use mavlink::dialects::common::MavCmd;
use nalgebra::{Vector2, Vector3};

use super::GeoPoint;
use super::plan::{MissionItem, Plan};
use crate::environment::geodesy::{Geodetic, LocalFrame};

/// Which limit is breached.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Breach {
    Horizontal,
    Vertical,
    Zone,
}

impl Breach {
    pub fn describe(self) -> &'static str {
        match self {
            Breach::Horizontal => "geofence breached (distance from home)",
            Breach::Vertical => "geofence breached (height above home)",
            Breach::Zone => "geofence breached (fence zone)",
        }
    }
}

/// The first limit `position` (local NED) breaches; `max_hor`, `max_ver`
/// of zero or less are no limit.
pub fn check(
    position: &Vector3<f64>,
    home: &Vector3<f64>,
    max_hor: f64,
    max_ver: f64,
    fence: &Plan,
    frame: &LocalFrame,
) -> Option<Breach> {
    if max_hor > 0.0 && (position.xy() - home.xy()).norm() > max_hor {
        return Some(Breach::Horizontal);
    }
    if max_ver > 0.0 && home.z - position.z > max_ver {
        return Some(Breach::Vertical);
    }
    let p = position.xy();
    let local = |item: &MissionItem| {
        let g = GeoPoint {
            lat_deg: item.lat_deg(),
            lon_deg: item.lon_deg(),
            alt_msl_m: 0.0,
        };
        frame
            .geodetic_to_ned(&Geodetic::from_degrees(g.lat_deg, g.lon_deg, g.alt_msl_m))
            .xy()
    };
    let items = &fence.items;
    let mut i = 0;
    while i < items.len() {
        let item = &items[i];
        use MavCmd::*;
        match item.command {
            MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION | MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION
                if item.params[0] > 0.0 =>
            {
                let r = f64::from(item.params[0]);
                let inside = r.is_finite() && (p - local(item)).norm() <= r;
                let inclusion = item.command == MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION;
                if inside != inclusion {
                    return Some(Breach::Zone);
                }
                i += 1;
            }
            MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
            | MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION => {
                let n = item.params[0];
                let n = if n.is_finite() && n >= 3.0 {
                    n as usize
                } else {
                    0
                };
                let end = i + n;
                if n == 0
                    || end > items.len()
                    || items[i..end].iter().any(|v| v.command != item.command)
                {
                    // A malformed polygon (PX4 rejects it at upload): skip
                    // the run of vertices of this kind.
                    i += items[i..]
                        .iter()
                        .take_while(|v| v.command == item.command)
                        .count();
                    continue;
                }
                let inside = inside_polygon(&p, items[i..end].iter().map(local));
                let inclusion = item.command == MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION;
                if inside != inclusion {
                    return Some(Breach::Zone);
                }
                i = end;
            }
            _ => i += 1,
        }
    }
    None
}

/// Even-odd ray casting (W. R. Franklin's `pnpoly`).
fn inside_polygon(p: &Vector2<f64>, vertices: impl Iterator<Item = Vector2<f64>> + Clone) -> bool {
    let mut inside = false;
    let mut prev = match vertices.clone().last() {
        Some(v) => v,
        None => return false,
    };
    for v in vertices {
        if (v.y > p.y) != (prev.y > p.y)
            && p.x < (prev.x - v.x) * (p.y - v.y) / (prev.y - v.y) + v.x
        {
            inside = !inside;
        }
        prev = v;
    }
    inside
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn polygon_inside_outside() {
        let square = [
            Vector2::new(0.0, 0.0),
            Vector2::new(10.0, 0.0),
            Vector2::new(10.0, 10.0),
            Vector2::new(0.0, 10.0),
        ];
        assert!(inside_polygon(
            &Vector2::new(5.0, 5.0),
            square.iter().copied()
        ));
        assert!(!inside_polygon(
            &Vector2::new(15.0, 5.0),
            square.iter().copied()
        ));
        assert!(!inside_polygon(
            &Vector2::new(5.0, -0.1),
            square.iter().copied()
        ));
    }

    #[test]
    fn distance_limits() {
        let frame = LocalFrame::new(Geodetic::from_degrees(47.0, 8.0, 400.0));
        let home = Vector3::zeros();
        let empty = Plan::default();
        let at = |n: f64, d: f64| Vector3::new(n, 0.0, d);
        assert_eq!(
            check(&at(99.0, -10.0), &home, 100.0, 50.0, &empty, &frame),
            None
        );
        assert_eq!(
            check(&at(101.0, -10.0), &home, 100.0, 50.0, &empty, &frame),
            Some(Breach::Horizontal)
        );
        assert_eq!(
            check(&at(0.0, -51.0), &home, 100.0, 50.0, &empty, &frame),
            Some(Breach::Vertical)
        );
        assert_eq!(check(&at(1e4, -1e3), &home, 0.0, 0.0, &empty, &frame), None);
    }

    #[test]
    fn circles_of_no_radius_and_return_points_fence_nothing() {
        let frame = LocalFrame::new(Geodetic::from_degrees(47.0, 8.0, 400.0));
        let item = |command, radius: f32| crate::autopilot::plan::MissionItem {
            command,
            frame: crate::autopilot::plan::ItemFrame::Global,
            autocontinue: true,
            params: [radius, 0.0, 0.0, 0.0],
            x: 470_000_000,
            y: 80_000_000,
            z: 0.0,
        };
        let fence = |items| Plan {
            items,
            current: 0,
            id: 1,
        };
        let far = Vector3::new(50.0, 0.0, -10.0);
        let home = Vector3::zeros();
        let ignored = fence(vec![
            item(MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 0.0),
            item(MavCmd::MAV_CMD_NAV_FENCE_RETURN_POINT, 0.0),
        ]);
        assert_eq!(check(&far, &home, 0.0, 0.0, &ignored, &frame), None);
        // A real inclusion circle of 20 m about home: 50 m out is a breach.
        let circle = fence(vec![item(MavCmd::MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, 20.0)]);
        assert_eq!(
            check(&far, &home, 0.0, 0.0, &circle, &frame),
            Some(Breach::Zone)
        );
    }
}
