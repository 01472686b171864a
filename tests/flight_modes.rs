//! The flight modes flown from streams, in closed loop (`closed_loop::Flight`):
//! OFFBOARD velocity and position setpoints and their loss, the sticks in
//! POSCTL and MANUAL, ORBIT and FOLLOW_TARGET, judged on ground truth. The
//! streams come every 50 ms, MAVSDK's rate (`offboard_impl.hpp`
//! SEND_INTERVAL_S), on the link clock, which here is the simulated time.

use std::time::Duration;

use dirigible::autopilot::input::{
    Input, Offboard, Sticks, TargetFix, TargetPosition, Trajectory, VelocityFrame,
};
use dirigible::autopilot::{Commander, GeoPoint, Outcome, Px4Mode, Request};
use dirigible::environment::geodesy::{Geodetic, LocalFrame};
use nalgebra::{Vector2, Vector3};

mod allocations;
mod closed_loop;

#[global_allocator]
static ALLOCATOR: allocations::Counting = allocations::Counting;

use closed_loop::{Flight, HOME, rms};

/// MAVSDK's setpoint interval.
const STREAM_MS: u64 = 50;

/// Runs `seconds`, giving the pilot `input(f)` every 50 ms and `each(f)`
/// every period.
fn stream(
    f: &mut Flight,
    seconds: f64,
    input: impl Fn(&Flight) -> Option<Input>,
    mut each: impl FnMut(&Flight),
) {
    let end = f.now + Duration::from_secs_f64(seconds);
    while f.now < end {
        if (f.now.as_millis() as u64).is_multiple_of(STREAM_MS)
            && let Some(i) = input(f)
        {
            let now = f.now;
            f.pilot.input(now, i);
        }
        f.step();
        each(f);
    }
}

fn velocity_ned(v: [f64; 3]) -> Input {
    Input::Offboard(Offboard::Trajectory(Trajectory {
        position: TargetPosition::Local([f64::NAN; 3]),
        velocity: v,
        velocity_frame: VelocityFrame::Ned,
        yaw: 0.0,
        yaw_rate: f64::NAN,
    }))
}

/// Armed, 10 m up and holding.
fn airborne(model: &str) -> Flight {
    let mut f = Flight::new(model, "", &[]);
    f.arm();
    f.takeoff(10.0);
    f
}

/// Tracks a velocity setpoint for `seconds`; the truth's RMS error after
/// `settle` seconds.
fn track(f: &mut Flight, v: [f64; 3], seconds: f64, settle: f64) -> f64 {
    let start = f.now;
    let mut errors = Vec::new();
    stream(
        f,
        seconds,
        |_| Some(velocity_ned(v)),
        |f| {
            if (f.now - start).as_secs_f64() >= settle {
                errors.push((f.truth_velocity_ned() - Vector3::from(v)).norm());
            }
        },
    );
    rms(&errors)
}

#[test]
fn offboard_velocity_ned_tracks_climb_north_and_west() {
    let mut f = airborne("cloudship");
    // OFFBOARD needs the stream first (PX4's mode requirement).
    assert!(matches!(
        f.request(Request::SetMode(Px4Mode::OFFBOARD)),
        Outcome::Denied(ref why) if why.contains("Offboard")
    ));
    stream(&mut f, 0.5, |_| Some(velocity_ned([0.0, 0.0, 0.0])), |_| {});
    assert_eq!(
        f.request(Request::SetMode(Px4Mode::OFFBOARD)),
        Outcome::Accepted
    );
    let climb = track(&mut f, [0.0, 0.0, -1.0], 10.0, 4.0);
    let north = track(&mut f, [1.5, 0.0, 0.0], 20.0, 8.0);
    let west = track(&mut f, [0.0, -1.5, 0.0], 20.0, 10.0);
    println!("velocity RMS after settling: climb {climb:.3}, north {north:.3}, west {west:.3} m/s");
    assert!(climb < 0.3 && north < 0.3 && west < 0.3);
}

#[test]
fn offboard_loss_holds_after_com_of_loss_t() {
    let mut f = airborne("cloudship");
    stream(&mut f, 1.0, |_| Some(velocity_ned([1.0, 0.0, 0.0])), |_| {});
    f.request(Request::SetMode(Px4Mode::OFFBOARD));
    stream(
        &mut f,
        10.0,
        |_| Some(velocity_ned([1.0, 0.0, 0.0])),
        |_| {},
    );
    assert_eq!(f.pilot.status().mode, Px4Mode::OFFBOARD);
    // The stream stops: COM_OF_LOSS_T (1 s) after the last setpoint, at
    // most 50 ms ago, the failsafe holds (no sticks for Position mode).
    let t = f
        .run_until(5.0, |_| {}, |f| f.pilot.status().mode != Px4Mode::OFFBOARD)
        .expect("the failsafe acts");
    println!("offboard loss acted {t:.3} s after the last setpoint");
    assert!((0.95..1.05).contains(&t), "{t}");
    assert_eq!(f.pilot.status().mode, Px4Mode::HOLD);
    assert!(f.texts.iter().any(|t| t.contains("no offboard signal")));
}

#[test]
fn position_control_from_sticks() {
    let mut f = airborne("cloudship");
    let sticks = |pitch: f64, throttle: f64, yaw: f64| {
        move |_: &Flight| {
            Some(Input::Sticks(Sticks {
                pitch,
                throttle,
                yaw,
                ..Sticks::CENTRED
            }))
        }
    };
    stream(&mut f, 0.5, sticks(0.0, 0.0, 0.0), |_| {});
    assert_eq!(
        f.request(Request::SetMode(Px4Mode::POSCTL)),
        Outcome::Accepted
    );
    let heading = |f: &Flight| f.sim.flight.state.attitude.euler_angles().2;
    // Forward stick for 10 s.
    let p0 = f.truth_position();
    let psi = heading(&f);
    stream(&mut f, 10.0, sticks(1.0, 0.0, 0.0), |_| {});
    let forward = (f.truth_position() - p0)
        .xy()
        .dot(&Vector2::new(psi.cos(), psi.sin()));
    // Centred: brakes, then holds for 30 s.
    stream(&mut f, 15.0, sticks(0.0, 0.0, 0.0), |_| {});
    let held = f.truth_position();
    let mut drift: f64 = 0.0;
    stream(&mut f, 30.0, sticks(0.0, 0.0, 0.0), |f| {
        drift = drift.max((f.truth_position() - held).xy().norm());
    });
    // Yaw stick right for 10 s.
    let psi0 = heading(&f);
    let mut turned: f64 = 0.0;
    let mut last = psi0;
    stream(&mut f, 10.0, sticks(0.0, 0.0, 1.0), |f| {
        let p = heading(f);
        turned += (p - last + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
            - std::f64::consts::PI;
        last = p;
    });
    // Throttle up for 10 s.
    let z0 = f.truth_position().z;
    stream(&mut f, 10.0, sticks(0.0, 1.0, 0.0), |_| {});
    let climbed = z0 - f.truth_position().z;
    println!(
        "forward {forward:.1} m, hold drift {drift:.2} m, turned {:.0}°, climbed {climbed:.1} m",
        turned.to_degrees()
    );
    assert!(forward >= 10.0);
    assert!(drift <= 2.0);
    assert!(turned.to_degrees() >= 90.0);
    assert!(climbed >= 5.0);
}

#[test]
fn orbit_keeps_its_radius_and_direction() {
    for radius in [15.0, -15.0] {
        let mut f = airborne("cloudship");
        let frame = LocalFrame::new(Geodetic::from_degrees(HOME.0, HOME.1, HOME.2));
        let c = frame.ned_to_geodetic(&Vector3::new(40.0, 0.0, 0.0));
        let home_alt = f.pilot.status().home.expect("home").position.alt_msl_m;
        let centre = GeoPoint {
            lat_deg: c.lat_deg(),
            lon_deg: c.lon_deg(),
            alt_msl_m: home_alt + 10.0,
        };
        assert_eq!(
            f.request(Request::Orbit {
                centre,
                radius_m: Some(radius),
                speed_mps: Some(2.0),
            }),
            Outcome::Accepted
        );
        let centre_ne = Vector2::new(40.0, 0.0);
        let mut errors = Vec::new();
        let mut turned = 0.0;
        let mut last: Option<f64> = None;
        let settle = 60.0;
        let start = f.now;
        f.run_for(settle + 150.0, |f| {
            let rel = f.truth_position().xy() - centre_ne;
            let angle = rel.y.atan2(rel.x);
            if (f.now - start).as_secs_f64() >= settle {
                errors.push(rel.norm() - radius.abs());
                if let Some(l) = last {
                    turned += (angle - l + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU)
                        - std::f64::consts::PI;
                }
                last = Some(angle);
            }
        });
        let turns = turned / std::f64::consts::TAU;
        println!(
            "radius {radius}: error RMS {:.2} m, {turns:.2} turns in 150 s",
            rms(&errors)
        );
        assert_eq!(f.pilot.status().mode, Px4Mode::ORBIT);
        assert!(rms(&errors) <= 2.0);
        // Clockwise (positive radius) seen from above is +angle in NED.
        assert!(
            turns.abs() >= 1.5 && turns.signum() == radius.signum(),
            "{turns}"
        );
    }
}

#[test]
fn follow_target_keeps_the_distance_behind_a_walking_target() {
    let mut f = Flight::new(
        "cloudship",
        "",
        &[(
            "FLW_TGT_DST",
            dirigible::autopilot::params::Value::Float(15.0),
        )],
    );
    f.arm();
    f.takeoff(10.0);
    assert_eq!(
        f.request(Request::SetMode(Px4Mode::FOLLOW_TARGET)),
        Outcome::Accepted
    );
    let frame = LocalFrame::new(Geodetic::from_degrees(HOME.0, HOME.1, HOME.2));
    let t0 = f.now;
    // A target walking north at 1 m/s from 10 m east of home, reporting
    // once a second as MAVSDK's follow_me does.
    let target = move |f: &Flight| {
        let t = (f.now - t0).as_secs_f64().min(100.0);
        Vector3::new(t, 10.0, 0.0)
    };
    let mut errors = Vec::new();
    let end = f.now + Duration::from_secs(110);
    while f.now < end {
        if (f.now.as_millis() as u64).is_multiple_of(1000) {
            let p = frame.ned_to_geodetic(&target(&f));
            let moving = (f.now - t0).as_secs_f64() < 100.0;
            let fix = TargetFix {
                lat_deg: p.lat_deg(),
                lon_deg: p.lon_deg(),
                alt_msl_m: HOME.2,
                velocity_ned: [if moving { 1.0 } else { 0.0 }, 0.0, 0.0],
            };
            let now = f.now;
            f.pilot.input(now, Input::Target(fix));
        }
        f.step();
        let t = (f.now - t0).as_secs_f64();
        if (40.0..100.0).contains(&t) {
            let d = (f.truth_position() - target(&f)).xy().norm();
            errors.push(d - 15.0);
        }
    }
    println!("follow distance error RMS {:.2} m", rms(&errors));
    assert!(rms(&errors) <= 3.0);
    // `stop` is a hold.
    assert_eq!(
        f.request(Request::SetMode(Px4Mode::HOLD)),
        Outcome::Accepted
    );
    let here = f.truth_position();
    f.run_for(30.0, |_| {});
    assert!((f.truth_position() - here).xy().norm() < 5.0);
}

fn position_ned(p: [f64; 3], yaw: f64) -> Input {
    Input::Offboard(Offboard::Trajectory(Trajectory {
        position: TargetPosition::Local(p),
        velocity: [f64::NAN; 3],
        velocity_frame: VelocityFrame::Ned,
        yaw,
        yaw_rate: f64::NAN,
    }))
}

/// MAVSDK's `offboard_position_ned.py`: the corners of a 20 m square at
/// 10 m with yaw 0, each reached as the vehicle estimates it (within 1 m,
/// slower than 0.2 m/s: the mission test's criterion) within 60 s, then
/// held for 20 s within 1 m RMS of where the ship stays (issue 12's
/// acceptance 2). Not met: holding a yaw, the ship corrects no error across
/// its nose below the 3 m at which it turns to the point, and each spot turn
/// to yaw 0 pushes it sideways by the tail's side force. Over seeds 1–8, at
/// the 24 corners where it had to turn, its estimate settled 0.65–2.8 m off
/// (1.6 m on average, more than 1 m at 21) and did not come within 1 m in
/// 60 s at 10; its holds kept within 0.10–1.25 m RMS of where it stayed.
#[test]
#[ignore = "open: a hold with a yaw cannot correct an error across the nose below 3 m (see the doc comment)"]
fn offboard_position_square_holds_each_corner() {
    let mut f = airborne("cloudship");
    let start = f.pilot.estimate().position_ned;
    let hold_start = move |_: &Flight| Some(position_ned([start.x, start.y, -10.0], 0.0));
    stream(&mut f, 0.5, hold_start, |_| {});
    assert_eq!(
        f.request(Request::SetMode(Px4Mode::OFFBOARD)),
        Outcome::Accepted
    );
    for (north, east) in [(20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 0.0)] {
        let corner = Vector2::new(north, east);
        let input = move |_: &Flight| Some(position_ned([north, east, -10.0], 0.0));
        let reached = |f: &Flight| {
            let e = f.pilot.estimate();
            (e.position_ned.xy() - corner).norm() < 1.0 && e.velocity_ned.xy().norm() < 0.2
        };
        let t0 = f.now;
        while !reached(&f) && (f.now - t0).as_secs_f64() < 60.0 {
            stream(&mut f, 0.05, input, |_| {});
        }
        let took = (f.now - t0).as_secs_f64();
        assert!(reached(&f), "corner ({north}, {east}) not reached in 60 s");
        let mut held = Vec::new();
        stream(&mut f, 20.0, input, |f| held.push(f.truth_position().xy()));
        let mean = held.iter().sum::<Vector2<f64>>() / held.len() as f64;
        let spread = rms(&held.iter().map(|p| (p - mean).norm()).collect::<Vec<_>>());
        println!("corner ({north}, {east}): reached in {took:.0} s, held within {spread:.2} m RMS");
        assert!(spread <= 1.0, "corner ({north}, {east}): {spread:.2} m RMS");
    }
}
