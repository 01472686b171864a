//! A UDP endpoint with a peer table, shaped like one of PX4's MAVLink
//! instances.
//!
//! PX4 SITL (`ROMFS/px4fmu_common/init.d-posix/px4-rc.mavlink`) binds local
//! port 18570+i and sends to 14550 for ground stations, and binds 14580+i and
//! sends to 14540+i for the API (MAVSDK); once someone speaks, it answers the
//! sender. rust-mavlink's `udpin` keeps only the last sender, so
//! QGroundControl and MAVProxy on one port would steal the link from each
//! other. Here every address that sent a valid HEARTBEAT is a peer until it
//! has been silent for the peer timeout, and every peer gets every message.
//!
//! A datagram alone makes no peer (except from the configured remote, which
//! is sent to anyway): every MAVLink component announces itself
//! with a 1 Hz HEARTBEAT (the MAVLink heartbeat microservice, which MAVSDK,
//! QGroundControl and MAVProxy send from the moment they connect), while a
//! spoofed or stray datagram would otherwise buy its source every
//! telemetry stream for the peer timeout — an amplifier (issue 18: 300
//! one-shot senders drew 76,800 frames in 10 s). Frames from anyone are
//! still delivered to the caller, as PX4 handles every message it receives;
//! only what is sent depends on the peer table. The table is bounded
//! ([`MAX_PEERS`]; the least recently heard peer gives way to a new one) and
//! so, optionally, is the link's total output ([`UdpConfig::max_output_bytes_per_s`],
//! PX4's `mavlink start -r`).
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

use std::io;
use std::net::{Ipv4Addr, SocketAddr, UdpSocket};
use std::time::{Duration, Instant};

use mavlink::MavlinkVersion;
use mavlink::dialects::common::MavMessage;
use rand::RngExt;

use crate::random::{self, SeededRng};

use super::frame::{self, Encoder, Frame, Header, RawFrame, decode_datagram};
use super::stats::LinkStats;
use super::unknown_command::UnknownCommandAck;

/// PX4's local port of the ground-station link of instance 0.
pub const GCS_LOCAL_PORT: u16 = 18570;
/// Where ground stations listen (QGroundControl's default).
pub const GCS_REMOTE_PORT: u16 = 14550;
/// PX4's local port of the API link of instance 0.
pub const API_LOCAL_PORT: u16 = 14580;
/// Where MAVSDK listens for instance 0.
pub const API_REMOTE_PORT: u16 = 14540;
/// Where MAVSDK listens for every instance above 9: PX4 sends them all to
/// one port, since 14540 + 10 would be the ground station's 14550.
pub const API_REMOTE_PORT_ABOVE_9: u16 = 14549;

/// The port PX4 instance `instance` sends its API link to: 14540 + N, and
/// 14549 above instance 9 (`px4-rc.mavlink`: `[ "$px4_instance" -gt 9 ] &&
/// udp_offboard_port_remote=14549`).
pub fn api_remote_port(instance: u8) -> u16 {
    if instance > 9 {
        API_REMOTE_PORT_ABOVE_9
    } else {
        API_REMOTE_PORT + u16::from(instance)
    }
}
/// Silence after which a peer is forgotten: several periods of the 1 Hz
/// heartbeat every MAVLink component sends, and longer than MAVSDK's own
/// 3 s heartbeat timeout.
pub const DEFAULT_PEER_TIMEOUT: Duration = Duration::from_secs(5);
/// The largest UDP payload over IPv4.
const MAX_DATAGRAM: usize = 65_507;
/// The most peers a link serves at once: a ground station, MAVProxy, a
/// MAVSDK script, a log viewer and then some; PX4 serves a single partner
/// per instance. A peer table of this size costs a few hundred bytes
/// whatever arrives.
pub const MAX_PEERS: usize = 16;
/// PX4 SITL's data rate of its GCS and API links, bytes per second of wall
/// time (`mavlink start -x -u … -r 4000000` in `px4-rc.mavlink`).
pub const PX4_SITL_LINK_RATE: u64 = 4_000_000;

/// Deliberate, seeded packet loss, for tests and fault injection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Loss {
    /// Chance that a datagram is dropped, applied to each direction alone.
    pub probability: f64,
    pub seed: u64,
}

/// How to set up a [`UdpLink`].
#[derive(Debug, Clone, PartialEq)]
pub struct UdpConfig {
    /// Local address to bind.
    pub bind: SocketAddr,
    /// Where to send while no peer is known.
    pub remote: Option<SocketAddr>,
    pub peer_timeout: Duration,
    /// The most peers served at once (at least 1).
    pub max_peers: usize,
    /// Bytes per second of wall time this link may send in all, every copy
    /// to every peer counted; what would exceed it is dropped and counted
    /// (`rate_limited`). `None`: no limit (links between our own sockets).
    pub max_output_bytes_per_s: Option<u64>,
    /// Our system and component id in the frames we send.
    pub system_id: u8,
    pub component_id: u8,
    pub loss: Option<Loss>,
}

fn localhost(port: u16) -> SocketAddr {
    SocketAddr::from((Ipv4Addr::LOCALHOST, port))
}

impl UdpConfig {
    /// Binds `bind`, no fixed remote, system 1, component 1 (the autopilot).
    pub fn new(bind: SocketAddr) -> Self {
        UdpConfig {
            bind,
            remote: None,
            peer_timeout: DEFAULT_PEER_TIMEOUT,
            max_peers: MAX_PEERS,
            max_output_bytes_per_s: None,
            system_id: 1,
            component_id: 1,
            loss: None,
        }
    }

    /// The ground-station link of PX4 instance `instance`:
    /// 127.0.0.1:18570+i towards 127.0.0.1:14550, at PX4 SITL's data rate.
    pub fn gcs(instance: u8) -> Self {
        UdpConfig {
            remote: Some(localhost(GCS_REMOTE_PORT)),
            max_output_bytes_per_s: Some(PX4_SITL_LINK_RATE),
            ..Self::new(localhost(GCS_LOCAL_PORT + u16::from(instance)))
        }
    }

    /// The API link of PX4 instance `instance`: 127.0.0.1:14580+i towards
    /// 127.0.0.1:[`api_remote_port`], at PX4 SITL's data rate.
    pub fn api(instance: u8) -> Self {
        UdpConfig {
            remote: Some(localhost(api_remote_port(instance))),
            max_output_bytes_per_s: Some(PX4_SITL_LINK_RATE),
            ..Self::new(localhost(API_LOCAL_PORT + u16::from(instance)))
        }
    }

    /// The same link sending to `remote` (PX4's `mavlink start -t PARTNER
    /// -o PORT`). A loopback remote keeps the loopback binding; any other
    /// is reached from every interface (the unspecified address, as PX4's
    /// MAVLink module binds), on the same local port, since a socket bound
    /// to 127.0.0.1 can send only to loopback.
    pub fn toward(self, remote: SocketAddr) -> Self {
        let bind = if remote.ip().is_loopback() {
            self.bind
        } else if remote.is_ipv4() {
            SocketAddr::from((Ipv4Addr::UNSPECIFIED, self.bind.port()))
        } else {
            SocketAddr::from((std::net::Ipv6Addr::UNSPECIFIED, self.bind.port()))
        };
        UdpConfig {
            bind,
            remote: Some(remote),
            ..self
        }
    }
}

/// An address that sent us a valid HEARTBEAT.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Peer {
    pub addr: SocketAddr,
    /// Sender of its latest frame.
    pub system_id: u8,
    pub component_id: u8,
    /// MAVLink 2 once it has sent a MAVLink 2 frame, which shows it reads
    /// them too; MAVLink 1 before.
    pub version: MavlinkVersion,
    pub last_seen: Instant,
}

/// The two directions draw from their own generators, so that the pattern
/// of each depends only on the seed and the number of datagrams that went
/// that way, not on how sends and receives interleave.
#[derive(Debug)]
struct LossRng {
    probability: f64,
    tx: SeededRng,
    rx: SeededRng,
}

/// A token bucket over the wall time the caller's polls report: `rate`
/// bytes a second, at most a tenth of a second's worth saved up.
#[derive(Debug)]
struct Budget {
    rate: f64,
    tokens: f64,
    refilled: Option<Instant>,
}

impl Budget {
    fn new(bytes_per_s: u64) -> Self {
        let rate = bytes_per_s as f64;
        Budget {
            rate,
            tokens: rate * 0.1,
            refilled: None,
        }
    }

    fn refill(&mut self, now: Instant) {
        if let Some(then) = self.refilled {
            let dt = now.saturating_duration_since(then).as_secs_f64();
            self.tokens = (self.tokens + self.rate * dt).min(self.rate * 0.1);
        }
        self.refilled = Some(now);
    }

    fn take(&mut self, bytes: usize) -> bool {
        let ok = self.tokens >= bytes as f64;
        if ok {
            self.tokens -= bytes as f64;
        }
        ok
    }
}

/// A non-blocking MAVLink endpoint on one UDP socket.
#[derive(Debug)]
pub struct UdpLink {
    socket: UdpSocket,
    remote: Option<SocketAddr>,
    peer_timeout: Duration,
    max_peers: usize,
    budget: Option<Budget>,
    peers: Vec<Peer>,
    encoder: Encoder,
    loss: Option<LossRng>,
    rx_buf: Box<[u8]>,
    stats: LinkStats,
}

impl UdpLink {
    pub fn bind(config: UdpConfig) -> io::Result<Self> {
        let loss = match config.loss {
            Some(Loss { probability, seed }) if (0.0..=1.0).contains(&probability) => {
                Some(LossRng {
                    probability,
                    tx: random::seeded(seed),
                    rx: random::seeded(seed ^ u64::MAX),
                })
            }
            Some(Loss { probability, .. }) => {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidInput,
                    format!("loss probability {probability} is not within [0, 1]"),
                ));
            }
            None => None,
        };
        let socket = UdpSocket::bind(config.bind)?;
        socket.set_nonblocking(true)?;
        Ok(UdpLink {
            socket,
            remote: config.remote,
            peer_timeout: config.peer_timeout,
            max_peers: config.max_peers.max(1),
            budget: config.max_output_bytes_per_s.map(Budget::new),
            peers: Vec::new(),
            encoder: Encoder::new(config.system_id, config.component_id),
            loss,
            rx_buf: vec![0; MAX_DATAGRAM].into_boxed_slice(),
            stats: LinkStats::default(),
        })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Where the link sends while no peer is known.
    pub fn remote(&self) -> Option<SocketAddr> {
        self.remote
    }

    /// The peers heard from within the peer timeout, as of the last poll.
    pub fn peers(&self) -> &[Peer] {
        &self.peers
    }

    pub fn stats(&self) -> &LinkStats {
        &self.stats
    }

    /// Receives every datagram waiting, appends its frames with their
    /// sender to `out`, learns the senders of HEARTBEATs (and the configured
    /// remote, from any frame) as peers, forgets
    /// peers silent for longer than the peer timeout at `now`, and refills
    /// the output budget up to `now`. Never blocks.
    pub fn poll(&mut self, now: Instant, out: &mut Vec<(SocketAddr, Frame)>) -> io::Result<()> {
        if let Some(budget) = &mut self.budget {
            budget.refill(now);
        }
        loop {
            let (len, from) = match self.socket.recv_from(&mut self.rx_buf) {
                Ok(received) => received,
                Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                // The ICMP port-unreachable of an earlier send to a remote
                // nobody listens on yet: Windows reports it on the next
                // receive, even on an unconnected socket.
                Err(e) if e.kind() == io::ErrorKind::ConnectionReset => continue,
                Err(e) => return Err(e),
            };
            if let Some(loss) = &mut self.loss
                && loss.rx.random_bool(loss.probability)
            {
                self.stats.injected_loss_rx += 1;
                continue;
            }
            let (peers, max_peers) = (&mut self.peers, self.max_peers);
            let (rx, evicted) = (&mut self.stats.rx, &mut self.stats.peers_evicted);
            let datagram = self.rx_buf.get(..len).unwrap_or_default();
            // The configured remote is sent to anyway: any valid frame from
            // it admits it, which amplifies nothing. PX4's simulator link
            // sends a single HEARTBEAT when it starts
            // (`SimulatorMavlink::run`), so a simulator started after it,
            // or restarted, hears only its HIL_ACTUATOR_CONTROLS.
            let from_remote = self.remote == Some(from);
            decode_datagram(datagram, rx, |frame| {
                let heartbeat = matches!(frame.message(), Some(MavMessage::HEARTBEAT(_)));
                if learn(
                    peers,
                    max_peers,
                    from,
                    &frame.header,
                    heartbeat || from_remote,
                    now,
                ) {
                    *evicted += 1;
                }
                out.push((from, frame));
            });
        }
        let timeout = self.peer_timeout;
        self.peers
            .retain(|p| now.saturating_duration_since(p.last_seen) <= timeout);
        Ok(())
    }

    /// Waits up to `timeout` for a datagram; true if one is waiting.
    pub fn wait_readable(&mut self, timeout: Duration) -> io::Result<bool> {
        super::wait_readable(&self.socket, timeout)
    }

    /// Sends `message` to every peer, or to the fixed remote while there is
    /// none; returns the MAVLink 2 frame sent. Peers that have only spoken
    /// MAVLink 1 get a MAVLink 1 copy under the same sequence number, or
    /// nothing if the message has no MAVLink 1 form. Failed sends are
    /// counted in the stats, not returned: one unreachable peer must not
    /// stop the others.
    pub fn send(&mut self, message: &MavMessage) -> RawFrame {
        self.send_encoded(|header| frame::encode(header, message))
    }

    /// [`UdpLink::send`] for a COMMAND_ACK the dialect cannot express.
    pub fn send_unknown_command_ack(&mut self, ack: &UnknownCommandAck) -> RawFrame {
        self.send_encoded(|header| Ok(ack.encode(header)))
    }

    /// Sends what `encode` makes of a header, as [`UdpLink::send`] tells.
    fn send_encoded(
        &mut self,
        encode: impl Fn(&Header) -> Result<RawFrame, frame::Mavlink2Only>,
    ) -> RawFrame {
        let header = self.encoder.next_header();
        let v2 = match encode(&header) {
            Ok(frame) => frame,
            // MAVLink 2 encodes every message; nothing to send otherwise.
            Err(_) => return RawFrame::default(),
        };
        if self.peers.is_empty()
            && let Some(remote) = self.remote
        {
            let _ = self.transmit(remote, &v2);
        }
        let mut v1 = None;
        for i in 0..self.peers.len() {
            let Some(&Peer { addr, version, .. }) = self.peers.get(i) else {
                break;
            };
            let frame = match version {
                MavlinkVersion::V2 => &v2,
                MavlinkVersion::V1 => {
                    let v1_header = Header {
                        version: MavlinkVersion::V1,
                        ..header
                    };
                    match v1.get_or_insert_with(|| encode(&v1_header)) {
                        Ok(frame) => frame,
                        Err(_) => continue,
                    }
                }
            };
            let _ = self.transmit(addr, frame);
        }
        v2
    }

    /// Sends `message` to one address, in MAVLink 1 if that is a peer that
    /// has only spoken MAVLink 1; returns the frame sent.
    pub fn send_to(&mut self, addr: SocketAddr, message: &MavMessage) -> io::Result<RawFrame> {
        let version = self
            .peers
            .iter()
            .find(|p| p.addr == addr)
            .map_or(MavlinkVersion::V2, |p| p.version);
        let header = Header {
            version,
            ..self.encoder.next_header()
        };
        let frame = frame::encode(&header, message)
            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
        self.transmit(addr, &frame)?;
        Ok(frame)
    }

    fn transmit(&mut self, to: SocketAddr, frame: &[u8]) -> io::Result<()> {
        if let Some(budget) = &mut self.budget
            && !budget.take(frame.len())
        {
            self.stats.rate_limited += 1;
            return Err(io::Error::new(
                io::ErrorKind::WouldBlock,
                "the link's output budget is spent",
            ));
        }
        if let Some(loss) = &mut self.loss
            && loss.tx.random_bool(loss.probability)
        {
            self.stats.injected_loss_tx += 1;
            return Ok(());
        }
        match self.socket.send_to(frame, to) {
            Ok(sent) => {
                self.stats.frames_out += 1;
                self.stats.bytes_out += sent as u64;
                Ok(())
            }
            Err(e) => {
                self.stats.send_errors += 1;
                Err(e)
            }
        }
    }
}

/// Updates the peer table for a frame from `addr`: a frame that `admits`
/// (a HEARTBEAT, or any frame from the configured remote) admits its
/// sender, any frame refreshes a known peer. When the table is full, the
/// least recently heard peer gives way; returns whether one did.
fn learn(
    peers: &mut Vec<Peer>,
    max_peers: usize,
    addr: SocketAddr,
    header: &Header,
    admits: bool,
    now: Instant,
) -> bool {
    if let Some(peer) = peers.iter_mut().find(|p| p.addr == addr) {
        peer.system_id = header.system_id;
        peer.component_id = header.component_id;
        peer.last_seen = now;
        if header.version == MavlinkVersion::V2 {
            peer.version = MavlinkVersion::V2;
        }
        return false;
    }
    if !admits {
        return false;
    }
    let mut evicted = false;
    if peers.len() >= max_peers
        && let Some(oldest) = peers
            .iter()
            .enumerate()
            .min_by_key(|(_, p)| p.last_seen)
            .map(|(i, _)| i)
    {
        peers.swap_remove(oldest);
        evicted = true;
    }
    peers.push(Peer {
        addr,
        system_id: header.system_id,
        component_id: header.component_id,
        version: header.version,
        last_seen: now,
    });
    evicted
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn api_ports_follow_px4_instances_and_stop_short_of_the_ground_station_port() {
        assert_eq!(api_remote_port(0), 14540);
        assert_eq!(api_remote_port(9), 14549);
        assert_eq!(api_remote_port(10), 14549);
        assert_eq!(api_remote_port(200), 14549);
        assert_eq!(UdpConfig::api(3).remote, Some(localhost(14543)));
    }

    #[test]
    fn a_remote_partner_is_reached_from_every_interface_a_loopback_one_from_loopback() {
        let near = UdpConfig::gcs(2).toward(SocketAddr::from(([127, 0, 0, 2], 14550)));
        assert_eq!(near.bind, localhost(18572));
        assert_eq!(near.remote, Some(SocketAddr::from(([127, 0, 0, 2], 14550))));
        let far = UdpConfig::api(1).toward(SocketAddr::from(([192, 168, 1, 20], 14541)));
        assert_eq!(far.bind, SocketAddr::from(([0, 0, 0, 0], 14581)));
        let v6 = UdpConfig::api(0).toward("[fe80::1]:14540".parse().unwrap());
        assert_eq!(v6.bind, "[::]:14580".parse().unwrap());
    }
    use mavlink::dialects::common::{HEARTBEAT_DATA, TIMESYNC_DATA};

    fn link() -> UdpLink {
        UdpLink::bind(UdpConfig::new(localhost(0))).unwrap()
    }

    /// Polls until `n` frames arrived or a second passed.
    fn receive(link: &mut UdpLink, n: usize) -> Vec<(SocketAddr, Frame)> {
        let deadline = Instant::now() + Duration::from_secs(1);
        let mut out = Vec::new();
        while out.len() < n && Instant::now() < deadline {
            link.poll(Instant::now(), &mut out).unwrap();
        }
        out
    }

    #[test]
    fn px4_ports() {
        let gcs = UdpConfig::gcs(0);
        assert_eq!(gcs.bind, localhost(18570));
        assert_eq!(gcs.remote, Some(localhost(14550)));
        let api = UdpConfig::api(2);
        assert_eq!(api.bind, localhost(14582));
        assert_eq!(api.remote, Some(localhost(14542)));
    }

    #[test]
    fn rejects_a_loss_probability_outside_0_1() {
        let config = UdpConfig {
            loss: Some(Loss {
                probability: 1.5,
                seed: 0,
            }),
            ..UdpConfig::new(localhost(0))
        };
        assert_eq!(
            UdpLink::bind(config).unwrap_err().kind(),
            io::ErrorKind::InvalidInput
        );
    }

    #[test]
    fn a_v1_peer_gets_v1_until_it_speaks_v2() {
        let mut vehicle = link();
        let gcs = UdpSocket::bind(localhost(0)).unwrap();
        gcs.set_read_timeout(Some(Duration::from_secs(1))).unwrap();
        let gcs_addr = gcs.local_addr().unwrap();
        let heartbeat = MavMessage::HEARTBEAT(HEARTBEAT_DATA::DEFAULT);
        let mut enc = Encoder::new(255, 190);
        let mut v1 = enc.next_header();
        v1.version = MavlinkVersion::V1;
        let to = vehicle.local_addr().unwrap();
        gcs.send_to(&frame::encode(&v1, &heartbeat).unwrap(), to)
            .unwrap();
        assert_eq!(receive(&mut vehicle, 1).len(), 1);
        assert_eq!(vehicle.peers()[0].version, MavlinkVersion::V1);
        assert_eq!(
            (
                vehicle.peers()[0].system_id,
                vehicle.peers()[0].component_id
            ),
            (255, 190)
        );

        let mut buf = [0; 300];
        let sent = vehicle.send(&MavMessage::TIMESYNC(TIMESYNC_DATA::DEFAULT));
        let n = gcs.recv(&mut buf).unwrap();
        let got = frame::decode_frame(&buf[..n]).unwrap();
        assert_eq!(got.header.version, MavlinkVersion::V1);
        assert_eq!(
            got.header.sequence,
            frame::decode_frame(&sent).unwrap().header.sequence
        );

        gcs.send_to(&enc.encode(&heartbeat), to).unwrap();
        assert_eq!(receive(&mut vehicle, 1).len(), 1);
        assert_eq!(vehicle.peers()[0].version, MavlinkVersion::V2);
        vehicle.send(&heartbeat);
        let n = gcs.recv(&mut buf).unwrap();
        assert_eq!(
            frame::decode_frame(&buf[..n]).unwrap().header.version,
            MavlinkVersion::V2
        );
        assert_eq!(vehicle.peers()[0].addr, gcs_addr);
    }

    #[test]
    fn any_frame_from_the_configured_remote_admits_it_and_only_from_it() {
        let px4 = UdpSocket::bind(localhost(0)).unwrap();
        let stranger = UdpSocket::bind(localhost(0)).unwrap();
        let mut sim = UdpLink::bind(UdpConfig {
            remote: Some(px4.local_addr().unwrap()),
            ..UdpConfig::new(localhost(0))
        })
        .unwrap();
        let to = sim.local_addr().unwrap();
        let timesync = Encoder::new(1, 1).encode(&MavMessage::TIMESYNC(TIMESYNC_DATA::DEFAULT));
        stranger.send_to(&timesync, to).unwrap();
        assert_eq!(receive(&mut sim, 1).len(), 1);
        assert!(sim.peers().is_empty(), "a stranger's frame admits nobody");
        px4.send_to(&timesync, to).unwrap();
        assert_eq!(receive(&mut sim, 1).len(), 1);
        let peers: Vec<_> = sim.peers().iter().map(|p| p.addr).collect();
        assert_eq!(peers, [px4.local_addr().unwrap()]);
    }
}
