//! Lockstep exchanges per second of `dirigible sim` (cloudship, TCP on
//! loopback) against a Rust client playing PX4, beside a bare TCP ping-pong
//! of the same frame sizes in the same run. An exchange is one HIL_SENSOR
//! (with the HIL_STATE_QUATERNION and, at 10 Hz, HIL_GPS that go with it) and
//! the HIL_ACTUATOR_CONTROLS answering it; the simulator steps 4 ms of
//! physics (4 × 1 ms) and samples its sensors in between.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use criterion::{Criterion, criterion_group, criterion_main};
use dirigible::config::{self, Scenario, Source};
use dirigible::daemon::sim::{Airship, Px4Endpoint, SimOptions};
use dirigible::daemon::{Recorder, Speed};
use dirigible::failures::Failures;
use dirigible::link::frame::Encoder;
use dirigible::link::{Decoder, MavMessage};
use dirigible::model::reduced::ReducedModel;
use dirigible::simulator::Simulator;
use mavlink::dialects::common::{
    HIL_ACTUATOR_CONTROLS_DATA, HilActuatorControlsFlags, MavModeFlag,
};

fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Starts the simulator's lockstep loop on a thread; returns its address.
fn start_simulator(stop: Arc<AtomicBool>) -> SocketAddr {
    let loaded = config::load_model("cloudship").expect("shipped");
    let reduced = ReducedModel::build(&loaded, &|_| {}).expect("builds");
    let scenario = Scenario::parse(Source::new(
        "bench.toml",
        "model = \"cloudship\"\nduration_s = 1.0\n[initial]\non_ground = true\n",
    ))
    .unwrap();
    let sim = Simulator::new(
        reduced,
        scenario,
        dirigible::model::DEFAULT_HOME,
        2026.9,
        Failures::default(),
    )
    .unwrap();
    let addr = SocketAddr::from(([127, 0, 0, 1], free_port()));
    std::thread::spawn(move || {
        let options = SimOptions {
            speed: Speed::Max,
            duration_s: None,
            udp_peer_timeout: Duration::from_secs(5),
        };
        let recorder = Recorder::new(None, None, &sim.flight.model).unwrap();
        let mut airship = [Airship {
            sim,
            recorder,
            endpoint: Px4Endpoint::Tcp(addr),
            instance: 0,
        }];
        dirigible::daemon::sim::run(&mut airship, &options, &stop).unwrap();
    });
    addr
}

/// PX4's side: answers every HIL_SENSOR with HIL_ACTUATOR_CONTROLS.
struct Px4 {
    stream: TcpStream,
    decoder: Decoder,
    encoder: Encoder,
    buf: Vec<u8>,
}

impl Px4 {
    fn connect(addr: SocketAddr) -> Self {
        let stream = loop {
            if let Ok(s) = TcpStream::connect(addr) {
                break s;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        stream.set_nodelay(true).unwrap();
        Self {
            stream,
            decoder: Decoder::new(),
            encoder: Encoder::new(1, 1),
            buf: vec![0; 4096],
        }
    }

    fn exchange(&mut self) {
        let time = loop {
            if let Some(f) = self.decoder.next_frame() {
                if let Some(MavMessage::HIL_SENSOR(s)) = f.into_message() {
                    break s.time_usec;
                }
                continue;
            }
            let n = self.stream.read(&mut self.buf).unwrap();
            assert!(n > 0, "simulator closed");
            self.decoder.push(&self.buf[..n]);
        };
        let controls = MavMessage::HIL_ACTUATOR_CONTROLS(HIL_ACTUATOR_CONTROLS_DATA {
            time_usec: time,
            flags: HilActuatorControlsFlags::from_bits_truncate(1),
            controls: [0.0; 16],
            mode: MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        });
        self.stream
            .write_all(&self.encoder.encode(&controls))
            .unwrap();
    }
}

/// An echo of the same sizes: 77 bytes (a HIL_SENSOR frame) for every 93
/// received (a HIL_ACTUATOR_CONTROLS frame).
fn start_bare_server() -> SocketAddr {
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = listener.local_addr().unwrap();
    std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        s.set_nodelay(true).unwrap();
        let mut inbound = [0u8; 93];
        let outbound = [0x55u8; 77];
        s.write_all(&outbound).unwrap();
        while s.read_exact(&mut inbound).is_ok() {
            if s.write_all(&outbound).is_err() {
                break;
            }
        }
    });
    addr
}

fn lockstep(c: &mut Criterion) {
    let stop = Arc::new(AtomicBool::new(false));
    let sim_addr = start_simulator(stop.clone());
    let mut px4 = Px4::connect(sim_addr);
    for _ in 0..500 {
        px4.exchange();
    }
    let bare_addr = start_bare_server();
    let mut bare = TcpStream::connect(bare_addr).unwrap();
    bare.set_nodelay(true).unwrap();
    let mut group = c.benchmark_group("lockstep");
    group.measurement_time(Duration::from_secs(8));
    group.bench_function("sim_exchange", |b| {
        b.iter_custom(|iters| {
            let t = Instant::now();
            for _ in 0..iters {
                px4.exchange();
            }
            t.elapsed()
        })
    });
    group.bench_function("bare_pingpong", |b| {
        let mut inbound = [0u8; 77];
        let outbound = [0xAAu8; 93];
        b.iter_custom(|iters| {
            let t = Instant::now();
            for _ in 0..iters {
                bare.read_exact(&mut inbound).unwrap();
                bare.write_all(&outbound).unwrap();
            }
            t.elapsed()
        })
    });
    group.finish();
    stop.store(true, Ordering::SeqCst);
}

criterion_group!(benches, lockstep);
criterion_main!(benches);
