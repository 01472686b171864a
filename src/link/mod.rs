//! MAVLink transport: framing, sockets, counters and telemetry logs. No
//! simulation logic lives here.
//!
//! - [`frame`] turns bytes into [`Frame`]s and messages into bytes. Its
//!   [`Decoder`] takes a TCP byte stream in pieces of any size;
//!   [`decode_datagram`] takes one UDP datagram. Both resynchronise after
//!   garbage and count every rejected input by [`Reject`] reason.
//! - [`udp`] is a vehicle-side endpoint like one of PX4's MAVLink instances: a
//!   bound socket that talks to a fixed remote until someone answers, then
//!   to every peer that has spoken recently.
//! - [`tcp`] is the simulator side of PX4's `simulator_mavlink` link: a
//!   server that PX4 connects to, one connection at a time.
//! - [`stats`] holds the counters each link keeps.
//! - [`tlog`] writes and reads `.tlog` files as QGroundControl, MAVProxy and
//!   pymavlink do.
//! - [`hil`] converts between the simulator's sensor frames and state and
//!   the PX4 simulator protocol's messages (the units boundary).
//!
//! Every socket is non-blocking and polled from the caller's loop between
//! physics steps; links take the current time from the caller and never
//! read a clock, so the lockstep loop stays in charge of time.

pub mod frame;
pub mod hil;
pub mod stats;
pub mod tcp;
pub mod tlog;
pub mod udp;

/// What a blocking one-byte `peek` under a read timeout says about a socket:
/// data waiting (or an error, which the caller's next `poll` reports), or
/// nothing before the timeout.
pub(crate) fn peeked_ready<T>(peek: std::io::Result<T>) -> bool {
    use std::io::ErrorKind;
    match peek {
        Ok(_) => true,
        Err(e) => !matches!(
            e.kind(),
            ErrorKind::WouldBlock | ErrorKind::TimedOut | ErrorKind::Interrupted
        ),
    }
}

pub use frame::{Decoder, Encoder, Frame, Header, RawFrame, decode_datagram, decode_frame};
pub use mavlink::MavlinkVersion;
pub use mavlink::dialects::common::MavMessage;
pub use stats::{DecodeStats, LinkStats, Reject};
pub use tcp::TcpServer;
pub use tlog::{TlogReader, TlogWriter};
pub use udp::{Loss, Peer, UdpConfig, UdpLink};
