//! The commands an airship carries out, sent as COMMAND_LONG the way a
//! ground station sends them and flown in closed loop
//! (`closed_loop::Flight`), judged on ground truth and simulated time:
//! DO_PAUSE_CONTINUE, NAV_LOITER_UNLIM, DO_LAND_START, DO_SET_ROI_LOCATION,
//! DO_FENCE_ENABLE and DO_MOTOR_TEST.

use dirigible::autopilot::params::Value;
use dirigible::autopilot::{Px4Mode, Request};
use mavlink::dialects::common::MavCmd::*;
use mavlink::dialects::common::MavResult::*;
use mavlink::dialects::common::{MISSION_ITEM_INT_DATA, MavMissionType};
use nalgebra::Vector2;

mod allocations;
mod closed_loop;

#[global_allocator]
static ALLOCATOR: allocations::Counting = allocations::Counting;

use closed_loop::{Flight, geo, item};

const NAN: f32 = f32::NAN;

/// Takeoff to 15 m, then waypoints 60 m north, 60 m north and east, and
/// `tail` after them.
fn mission(
    tail: &[(mavlink::dialects::common::MavCmd, Option<(f64, f64)>)],
) -> Vec<MISSION_ITEM_INT_DATA> {
    let nan = f32::NAN;
    let mut items = vec![
        item(0, MAV_CMD_NAV_TAKEOFF, [0.0, 0.0, 0.0, nan], None, 15.0),
        item(
            1,
            MAV_CMD_NAV_WAYPOINT,
            [0.0, 0.0, 0.0, nan],
            Some((60.0, 0.0)),
            15.0,
        ),
        item(
            2,
            MAV_CMD_NAV_WAYPOINT,
            [0.0, 0.0, 0.0, nan],
            Some((60.0, 60.0)),
            15.0,
        ),
    ];
    for &(command, at) in tail {
        let seq = items.len() as u16;
        items.push(item(seq, command, [0.0, 0.0, 0.0, nan], at, 15.0));
    }
    items
}

fn start_mission(f: &mut Flight) {
    f.arm();
    assert_eq!(
        f.command(MAV_CMD_MISSION_START, [0.0; 7]),
        MAV_RESULT_ACCEPTED
    );
}

fn ground_speed(f: &Flight) -> f64 {
    f.truth_velocity_ned().xy().norm()
}

#[test]
fn pause_holds_the_ship_and_continue_resumes_the_mission() {
    let mut f = Flight::new("cloudship", "", &[]);
    f.upload(&mission(&[]), MavMissionType::MAV_MISSION_TYPE_MISSION);
    start_mission(&mut f);
    // On the first leg, flying at cruise speed: pause.
    f.run_until(
        240.0,
        |_| {},
        |f| f.reached.contains(&0) && f.truth_position().x > 30.0,
    )
    .expect("flies the first leg");
    let speed_at_pause = ground_speed(&f);
    let current = f.pilot.status().mission_current;
    assert_eq!(
        f.command(
            MAV_CMD_DO_PAUSE_CONTINUE,
            [0.0, NAN, NAN, NAN, NAN, NAN, NAN]
        ),
        MAV_RESULT_ACCEPTED
    );
    assert_eq!(f.pilot.status().mode, Px4Mode::HOLD);
    let paused_at = f.truth_position().xy();
    let mut index_moved = false;
    f.run_for(40.0, |f| {
        index_moved |= f.pilot.status().mission_current != current
    });
    let speed_paused = ground_speed(&f);
    let drift = (f.truth_position().xy() - paused_at).norm();
    println!(
        "paused at {speed_at_pause:.2} m/s on item {current}: after 40 s {speed_paused:.2} m/s, \
         {drift:.1} m from where it paused"
    );
    assert!(speed_at_pause > 1.0);
    assert!(speed_paused < 0.3, "the ship stops");
    assert!(
        !index_moved && !f.reached.contains(&1),
        "the mission does not advance"
    );

    assert_eq!(
        f.command(
            MAV_CMD_DO_PAUSE_CONTINUE,
            [1.0, NAN, NAN, NAN, NAN, NAN, NAN]
        ),
        MAV_RESULT_ACCEPTED
    );
    assert_eq!(f.pilot.status().mode, Px4Mode::MISSION);
    let resumed = f.run_until(120.0, |_| {}, |f| f.reached.contains(&1));
    println!("continued: item 1 reached {resumed:?} s later");
    assert!(resumed.is_some());
}

#[test]
fn loiter_unlimited_holds_at_its_point_or_here() {
    let mut f = Flight::new("cloudship", "", &[]);
    f.arm();
    f.takeoff(15.0);
    let (lat, lon) = geo(0.0, 40.0);
    let alt = f.above_home(15.0) as f32;
    assert_eq!(
        f.command(
            MAV_CMD_NAV_LOITER_UNLIM,
            [
                NAN,
                NAN,
                NAN,
                NAN,
                lat as f32 * 1e-7,
                lon as f32 * 1e-7,
                alt
            ]
        ),
        MAV_RESULT_ACCEPTED
    );
    assert_eq!(f.pilot.status().mode, Px4Mode::HOLD);
    f.run_for(90.0, |_| {});
    let mut worst = 0.0f64;
    f.run_for(30.0, |f| {
        worst = worst.max((f.truth_position().xy() - Vector2::new(0.0, 40.0)).norm())
    });
    println!("NAV_LOITER_UNLIM 40 m east: within {worst:.2} m of it for 30 s");
    // At the point as the vehicle counts it: within NAV_ACC_RAD (5 m). The
    // ship holds its estimated position, whose error follows the receiver's
    // minute-long wander (the estimator's GPS wander state), and
    // COMMAND_LONG carries lat/lon as float32 (about 0.5 m here).
    assert!(worst < 5.0);

    // Latitude and longitude 0: hold here.
    f.request(Request::Reposition {
        target: dirigible::autopilot::GeoPoint {
            lat_deg: f64::from(geo(40.0, 40.0).0) * 1e-7,
            lon_deg: f64::from(geo(40.0, 40.0).1) * 1e-7,
            alt_msl_m: f.above_home(15.0),
        },
        speed_mps: None,
        yaw_deg: None,
    });
    f.run_until(60.0, |_| {}, |f| f.truth_position().x > 15.0)
        .expect("on its way north");
    assert_eq!(
        f.command(
            MAV_CMD_NAV_LOITER_UNLIM,
            [NAN, NAN, NAN, NAN, 0.0, 0.0, NAN]
        ),
        MAV_RESULT_ACCEPTED
    );
    let at = f.truth_position().xy();
    f.run_for(40.0, |_| {});
    // Held: over the last 20 s slow on average and within NAV_ACC_RAD of
    // one place (a hold that turns to its point moves now and then, so the
    // speed at one instant says little).
    let (mut speeds, mut places) = (Vec::new(), Vec::new());
    f.run_for(20.0, |f| {
        speeds.push(ground_speed(f));
        places.push(f.truth_position().xy());
    });
    let mean_speed = speeds.iter().sum::<f64>() / speeds.len() as f64;
    let spread = places
        .iter()
        .map(|p| (p - places[0]).norm())
        .fold(0.0, f64::max);
    let stopped = (f.truth_position().xy() - at).norm();
    println!(
        "NAV_LOITER_UNLIM at 0, 0: holds {stopped:.1} m from where it was asked; over its last 20 s \
         {mean_speed:.2} m/s on average, within {spread:.2} m"
    );
    assert!(
        f.truth_position().x < 40.0 - 10.0,
        "not flown on to the old target"
    );
    assert!(mean_speed < 0.3 && spread < 5.0);
}

#[test]
fn land_start_jumps_to_the_landing_and_lands() {
    let mut f = Flight::new("cloudship", "", &[]);
    let items = mission(&[
        (MAV_CMD_DO_LAND_START, None),
        (MAV_CMD_NAV_WAYPOINT, Some((0.0, 20.0))),
        (MAV_CMD_NAV_LAND, Some((0.0, 20.0))),
    ]);
    // No mission yet: CANCELLED, as PX4.
    assert_eq!(
        f.command(MAV_CMD_DO_LAND_START, [NAN; 7]),
        MAV_RESULT_CANCELLED
    );
    f.upload(&items, MavMissionType::MAV_MISSION_TYPE_MISSION);
    start_mission(&mut f);
    f.run_until(
        240.0,
        |_| {},
        |f| f.reached.contains(&0) && f.truth_position().x > 20.0,
    )
    .expect("flies the first leg");
    assert_eq!(
        f.command(MAV_CMD_DO_LAND_START, [NAN; 7]),
        MAV_RESULT_ACCEPTED
    );
    let landed = f.run_until(400.0, |_| {}, |f| !f.pilot.status().armed);
    let off = (f.truth_position().xy() - Vector2::new(0.0, 20.0)).norm();
    println!(
        "DO_LAND_START on the first leg: reached {:?}, disarmed after {landed:?} s, \
         {off:.1} m from the landing point",
        f.reached
    );
    assert!(landed.is_some());
    assert!(
        !f.reached.contains(&1) && !f.reached.contains(&2),
        "the rest skipped"
    );
    assert!(f.reached.contains(&4) && f.reached.contains(&5));
    assert!(off < 5.0);
}

#[test]
fn roi_turns_a_hold_in_calm_air_to_face_it() {
    let mut f = Flight::new("cloudship", "", &[]);
    f.arm();
    f.takeoff(15.0);
    let yaw = |f: &Flight| f.sim.flight.state.attitude.euler_angles().2.to_degrees();
    let off_bearing = |f: &Flight| {
        let d = Vector2::new(0.0, 60.0) - f.truth_position().xy();
        ((yaw(f) - d.y.atan2(d.x).to_degrees() + 540.0).rem_euclid(360.0) - 180.0).abs()
    };
    let before = off_bearing(&f);
    let (lat, lon) = geo(0.0, 60.0);
    let alt = f.above_home(0.0) as f32;
    assert_eq!(
        f.command(
            MAV_CMD_DO_SET_ROI_LOCATION,
            [
                0.0,
                NAN,
                NAN,
                NAN,
                lat as f32 * 1e-7,
                lon as f32 * 1e-7,
                alt
            ]
        ),
        MAV_RESULT_ACCEPTED
    );
    // Turning at AS_YAWR_MAX (20°/s) takes 4.5 s for the quarter turn.
    let turned = f.run_until(15.0, |_| {}, |f| off_bearing(f) < 5.0);
    // Then it faces it while still through the air; a drift of the hold
    // large enough to fly back from is flown nose first.
    let (mut facing, mut periods) = (0usize, 0usize);
    f.run_for(120.0, |f| {
        periods += 1;
        facing += usize::from(off_bearing(f) < 10.0);
    });
    let share = facing as f64 / periods as f64;
    println!(
        "ROI 60 m east: {before:.1}° off its bearing when set; within 5° after {turned:?} s; \
         within 10° {:.0} % of the next 120 s",
        100.0 * share
    );
    assert!(before > 30.0, "the hold faced elsewhere before");
    assert!(turned.is_some());
    assert!(share > 0.5);
    assert_eq!(
        f.command(MAV_CMD_DO_SET_ROI_NONE, [0.0; 7]),
        MAV_RESULT_ACCEPTED
    );
}

#[test]
fn fence_enable_switches_the_breach_failsafe() {
    let mut f = Flight::new(
        "cloudship",
        "",
        &[
            ("GF_MAX_VER_DIST", Value::Float(12.0)),
            ("GF_ACTION", Value::Int(1)),
        ],
    );
    f.arm();
    assert_eq!(
        f.command(MAV_CMD_DO_FENCE_ENABLE, [0.0; 7]),
        MAV_RESULT_ACCEPTED
    );
    f.takeoff(15.0);
    f.run_for(10.0, |_| {});
    let breached = |f: &Flight| f.texts.iter().any(|t| t.contains("geofence"));
    assert!(
        !breached(&f) && !f.pilot.status().failsafe,
        "disabled: 15 m is no breach"
    );
    assert_eq!(
        f.command(MAV_CMD_DO_FENCE_ENABLE, [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        MAV_RESULT_ACCEPTED
    );
    let t = f.run_until(1.0, |_| {}, breached);
    println!("fence enabled at 15 m with a 12 m ceiling: breach after {t:?} s");
    assert!(t.is_some());
}

#[test]
fn motor_test_spins_one_motor_on_the_ground_and_stops() {
    let mut f = Flight::new("cloudship", "", &[]);
    f.run_for(2.0, |_| {});
    let thrusters = f.sim.flight.model.reduced.airframe.thrusters.clone();
    // Motor 2 at 40 % for 1.5 s.
    assert_eq!(
        f.command(MAV_CMD_DO_MOTOR_TEST, [2.0, 0.0, 40.0, 1.5, 0.0, 0.0, 0.0]),
        MAV_RESULT_ACCEPTED
    );
    let start = f.now;
    let (mut tested, mut others, mut after) = (f64::INFINITY, 0.0f64, 0.0f64);
    f.run_for(3.0, |f| {
        let t = (f.now - start).as_secs_f64();
        let thrust = &f.sim.flight.state.thrust;
        if (0.5..1.5).contains(&t) {
            tested = tested.min(thrust[1]);
            for (i, v) in thrust.iter().enumerate() {
                if i != 1 {
                    others = others.max(v.abs());
                }
            }
        }
        if t > 2.5 {
            after = after.max(thrust.iter().fold(0.0, |m, v| m.max(v.abs())));
        }
    });
    let full = thrusters[1].max_thrust;
    println!(
        "motor test 2 at 40 %: {tested:.3} N of {full:.2} N from 0.5 to 1.5 s, others {others:.3} N; \
         after the timeout {after:.4} N"
    );
    assert!(tested > 0.3 * full && tested < 0.5 * full);
    assert_eq!(others, 0.0);
    assert!(after < 0.01 * full, "stopped at the timeout");
    assert!(!f.pilot.status().armed);

    // Armed: DENIED, as PX4.
    f.arm();
    assert_eq!(
        f.command(MAV_CMD_DO_MOTOR_TEST, [1.0, 0.0, 40.0, 1.0, 0.0, 0.0, 0.0]),
        MAV_RESULT_DENIED
    );
}
