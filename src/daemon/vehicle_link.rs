//! One of a vehicle's MAVLink links, whatever carries it: PX4's UDP
//! endpoints (the ground station's and the API's) or, on request, a TCP
//! server for ground stations that prefer TCP. The run loop polls and sends
//! through this alone.

use std::net::SocketAddr;
use std::time::Instant;

use mavlink::dialects::common::MavMessage;

use crate::link::{Frame, LinkStats, RawFrame, TcpClients, UdpLink, UnknownCommandAck};

pub enum VehicleLink {
    Udp(UdpLink),
    Tcp(TcpClients),
}

impl VehicleLink {
    /// What arrived since the last poll, with its sender; never blocks.
    pub fn poll(
        &mut self,
        now: Instant,
        out: &mut Vec<(SocketAddr, Frame)>,
    ) -> std::io::Result<()> {
        match self {
            VehicleLink::Udp(u) => u.poll(now, out),
            VehicleLink::Tcp(t) => t.poll(out),
        }
    }

    /// Sends `message` to every peer (or client); the frame, for the log.
    pub fn send(&mut self, message: &MavMessage) -> RawFrame {
        match self {
            VehicleLink::Udp(u) => u.send(message),
            VehicleLink::Tcp(t) => t.send(message),
        }
    }

    pub fn send_unknown_command_ack(&mut self, ack: &UnknownCommandAck) -> RawFrame {
        match self {
            VehicleLink::Udp(u) => u.send_unknown_command_ack(ack),
            VehicleLink::Tcp(t) => t.send_unknown_command_ack(ack),
        }
    }

    pub fn stats(&self) -> LinkStats {
        match self {
            VehicleLink::Udp(u) => *u.stats(),
            VehicleLink::Tcp(t) => t.stats(),
        }
    }

    /// Where it is bound, and (UDP) where it sends before anyone speaks,
    /// for the banner.
    pub fn ends(&self) -> (std::io::Result<SocketAddr>, Option<SocketAddr>) {
        match self {
            VehicleLink::Udp(u) => (u.local_addr(), u.remote()),
            VehicleLink::Tcp(t) => (t.local_addr(), None),
        }
    }
}
