//! `dirigible run`'s loop: the embedded autopilot flies the same flight
//! whether its sensor link is a function call or real UDP sockets on
//! loopback, the same seed gives the same flight, bit for bit, and an
//! airship flown beside others in one world flies the flight it flies alone.

use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use dirigible::autopilot::params::Params;
use dirigible::autopilot::pilot::Pilot;
use dirigible::autopilot::{Commander, GeoPoint, Outcome, Request};
use dirigible::battery::Battery;
use dirigible::config::{self, Scenario, Source};
use dirigible::daemon::run::{self, HilTransport, RunOptions, Vehicle};
use dirigible::daemon::vehicle_link::VehicleLink;
use dirigible::daemon::{Recorder, Speed};
use dirigible::failures::Failures;
use dirigible::link::{UdpConfig, UdpLink};
use dirigible::model::reduced::ReducedModel;
use dirigible::simulator::Simulator;
use dirigible::vehicle::telemetry::StreamProfile;
use dirigible::vehicle::{Identity, Services};

const HOME: (f64, f64, f64) = (47.397742, 8.545594, 488.0);

/// One airship resting on the ground `north_m` north of home, its sensors
/// drawn from `sensor_seed` (the wind's seed is the scenario's, 5), its
/// truth written to `truth-INSTANCE.csv` in `dir`.
fn vehicle(
    reduced: &ReducedModel,
    hil: HilTransport,
    instance: u8,
    north_m: f64,
    sensor_seed: u64,
    dir: &Path,
) -> Vehicle {
    let loaded = config::load_model("cloudship").expect("shipped");
    let scenario = Scenario::parse(Source::new(
        "run.toml",
        format!(
            "model = \"cloudship\"\nduration_s = 1.0\nseed = 5\n[initial]\non_ground = true\nposition_ned_m = [{north_m}, 0.0, 0.0]\n"
        ),
    ))
    .expect("scenario");
    let battery = Battery::new(
        loaded
            .file
            .battery
            .as_ref()
            .expect("cloudship has a battery"),
        &loaded.file.thrusters,
    );
    let sim = Simulator::new(reduced.clone(), scenario, HOME, 2026.9, Failures::default())
        .expect("simulator")
        .with_sensor_seed(sensor_seed)
        .with_battery(battery);
    let identity = Identity {
        system_id: instance + 1,
        ..Identity::default()
    };
    let services = Services::new(
        identity,
        &[StreamProfile::Normal, StreamProfile::Onboard],
        Params::default(),
    );
    let pilot = Pilot::new(
        &sim.flight.model.reduced.airframe,
        services.params(),
        GeoPoint {
            lat_deg: HOME.0,
            lon_deg: HOME.1,
            alt_msl_m: HOME.2,
        },
    );
    // Links on free ports: nobody listens, which is the daemon's usual
    // state before a ground station connects.
    let loopback = SocketAddr::from(([127, 0, 0, 1], 0));
    let links: Vec<VehicleLink> = (0..2)
        .map(|_| VehicleLink::Udp(UdpLink::bind(UdpConfig::new(loopback)).expect("bind")))
        .collect();
    let recorder = Recorder::new(None, Some(&truth_path(dir, instance)), &sim.flight.model)
        .expect("truth file");
    Vehicle {
        sim,
        pilot,
        services,
        links,
        recorder,
        instance,
        system_id: identity.system_id,
        hil,
        params_path: dir.join(format!("params-{instance}.toml")),
    }
}

fn truth_path(dir: &Path, instance: u8) -> PathBuf {
    dir.join(format!("truth-{instance}.csv"))
}

/// Flies `vehicles` together: 20 s on the ground, then each is armed and
/// told to take off to 10 m, 40 s more. Returns their truth CSVs.
fn flight(mut vehicles: Vec<Vehicle>, dir: &Path) -> Vec<String> {
    let stop = Arc::new(AtomicBool::new(false));
    let leg = |vehicles: &mut [Vehicle], until_s: f64| {
        let options = RunOptions {
            speed: Speed::Max,
            duration_s: Some(until_s),
        };
        let reports = run::run(vehicles, &options, &stop).expect("runs");
        assert_eq!(reports.len(), vehicles.len());
        reports
    };
    leg(&mut vehicles, 20.0);
    for v in &mut vehicles {
        assert_eq!(
            v.pilot.request(Request::Arm { force: false }),
            Outcome::Accepted
        );
        let takeoff = v.pilot.request(Request::Takeoff {
            alt_msl_m: HOME.2 + 10.0,
        });
        assert!(
            matches!(takeoff, Outcome::Accepted | Outcome::InProgress),
            "{takeoff:?}"
        );
    }
    for report in leg(&mut vehicles, 60.0) {
        assert_eq!(report.controls_refused, 0);
    }
    let instances: Vec<u8> = vehicles.iter().map(|v| v.instance).collect();
    drop(vehicles);
    instances
        .into_iter()
        .map(|i| std::fs::read_to_string(truth_path(dir, i)).expect("truth written"))
        .collect()
}

/// A truth CSV's column `column` of its first and last rows.
fn first_and_last(truth: &str, column: usize) -> (f64, f64) {
    let value = |row: &str| -> f64 { row.split(',').nth(column).unwrap().parse().unwrap() };
    let first = truth.lines().nth(1).expect("rows");
    let last = truth.lines().last().expect("rows");
    (value(first), value(last))
}

#[test]
fn the_sensor_link_over_udp_flies_the_flight_it_flies_in_process() {
    let loaded = config::load_model("cloudship").expect("shipped");
    let reduced = ReducedModel::build(&loaded, &|_| {}).expect("builds");
    let dir = tempfile::tempdir().expect("temp dir");
    let d = dir.path();
    let fly_one = |hil, instance| {
        let v = vehicle(&reduced, hil, instance, 0.0, 5, d);
        flight(vec![v], d).pop().expect("one flight")
    };
    let in_process = fly_one(HilTransport::InProcess, 201);
    let over_udp = fly_one(HilTransport::Udp, 202);
    let again = fly_one(HilTransport::InProcess, 203);

    let (start, end) = first_and_last(&in_process, 3);
    let climbed = start - end;
    println!(
        "{} truth rows; climbed {climbed:.2} m in 40 s after the takeoff command",
        in_process.lines().count() - 1
    );
    assert!(climbed > 5.0, "the pilot took off: {climbed} m");
    assert!(in_process == over_udp, "HIL over UDP changed the flight");
    assert!(in_process == again, "the same seed flew a different flight");

    // The same airship with a second one 20 m north of it, on the same
    // clock (`--count 2`): it flies exactly its lone flight, so neither its
    // links, nor its autopilot, nor its physics hear the other; the other
    // flies a flight of its own from its own start.
    let pair = vec![
        vehicle(&reduced, HilTransport::InProcess, 204, 0.0, 5, d),
        vehicle(&reduced, HilTransport::Udp, 205, 20.0, 6, d),
    ];
    let flights = flight(pair, d);
    assert!(
        flights[0] == in_process,
        "flying beside another airship changed the flight"
    );
    let (north_start, north_end) = first_and_last(&flights[1], 1);
    let (down_start, down_end) = first_and_last(&flights[1], 3);
    println!(
        "second airship: from {north_start:.2} m north to {north_end:.2} m, climbed {:.2} m",
        down_start - down_end
    );
    assert!((north_start - 20.0).abs() < 0.5, "{north_start}");
    assert!(down_start - down_end > 5.0, "the second pilot took off");
    assert!(flights[1] != flights[0]);
}
