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
//! - [`tcp_clients`] serves ground stations that prefer TCP: every client
//!   at once, each getting every frame.
//! - [`unknown_command`] reads and answers commands whose id the dialect
//!   does not define, which rust-mavlink cannot represent.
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
pub mod tcp_clients;
pub mod tlog;
pub mod udp;
pub mod unknown_command;

/// Blocks until `socket` is readable (data, a pending connection, an error
/// or a closed peer: the caller's next `poll` tells which) or `timeout`
/// passes; true if it is readable. One `poll(2)`: the socket stays
/// non-blocking and wakes the caller the moment a frame arrives.
#[cfg(unix)]
pub(crate) fn wait_readable(
    socket: &impl std::os::fd::AsRawFd,
    timeout: std::time::Duration,
) -> std::io::Result<bool> {
    let mut fd = libc::pollfd {
        fd: socket.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    };
    // Whole milliseconds, rounded up so that a short wait still waits.
    let ms = timeout.as_micros().div_ceil(1000).min(i32::MAX as u128) as libc::c_int;
    // SAFETY: `fd` is one valid pollfd for the duration of the call.
    let n = unsafe { libc::poll(&mut fd, 1, ms) };
    match n {
        n if n > 0 => Ok(true),
        0 => Ok(false),
        _ => {
            let e = std::io::Error::last_os_error();
            if e.kind() == std::io::ErrorKind::Interrupted {
                Ok(false)
            } else {
                Err(e)
            }
        }
    }
}

/// Without `poll(2)`: a short sleep, then the caller polls.
#[cfg(not(unix))]
pub(crate) fn wait_readable<T>(_socket: &T, timeout: std::time::Duration) -> std::io::Result<bool> {
    std::thread::sleep(timeout.min(std::time::Duration::from_millis(1)));
    Ok(true)
}

pub use frame::{Body, Decoder, Encoder, Frame, Header, RawFrame, decode_datagram, decode_frame};
pub use mavlink::MavlinkVersion;
pub use mavlink::dialects::common::MavMessage;
pub use stats::{DecodeStats, LinkStats, Reject};
pub use tcp::TcpServer;
pub use tcp_clients::TcpClients;
pub use tlog::{TlogReader, TlogWriter};
pub use udp::{Loss, Peer, UdpConfig, UdpLink};
pub use unknown_command::{UnknownCommand, UnknownCommandAck};
