//! A vehicle-side TCP server for ground stations that prefer TCP to UDP
//! (QGroundControl's TCP link, MAVProxy's `--master tcp:HOST:PORT`,
//! pymavlink's `tcp:`). PX4 SITL serves MAVLink over UDP only; ArduPilot's
//! SITL serves its console on TCP 5760, the port those tools default to.
//!
//! Unlike [`super::tcp::TcpServer`] (PX4's simulator link, one peer at a
//! time), every client is served at once, up to [`MAX_CLIENTS`]: each gets
//! every frame the link sends, and each one's frames are decoded on their
//! own. A client that stops reading (more than [`MAX_PENDING`] unsent) or
//! closes is dropped; the others go on.
// Input from the network reaches this module: no unwrap, expect, panic or
// unchecked indexing outside its tests (issue 18).
#![cfg_attr(
    not(test),
    deny(
        clippy::unwrap_used,
        clippy::expect_used,
        clippy::indexing_slicing,
        clippy::panic
    )
)]

use std::io::{self, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};

use mavlink::dialects::common::MavMessage;

use super::frame::{Decoder, Encoder, Frame, RawFrame};
use super::stats::{DecodeStats, LinkStats};
use super::unknown_command::UnknownCommandAck;

/// The most clients served at once (as a UDP link's peers).
pub const MAX_CLIENTS: usize = super::udp::MAX_PEERS;
/// Unsent bytes beyond which a client counts as no longer reading.
pub const MAX_PENDING: usize = 256 * 1024;

struct Client {
    stream: TcpStream,
    peer: SocketAddr,
    decoder: Decoder,
    pending: Vec<u8>,
    gone: bool,
}

pub struct TcpClients {
    listener: TcpListener,
    clients: Vec<Client>,
    encoder: Encoder,
    stats: LinkStats,
    /// What the decoders of closed connections counted.
    closed_rx: DecodeStats,
}

impl TcpClients {
    /// Listens on `addr`; frames sent carry `system_id` and `component_id`.
    pub fn bind(addr: SocketAddr, system_id: u8, component_id: u8) -> io::Result<Self> {
        let listener = TcpListener::bind(addr)?;
        listener.set_nonblocking(true)?;
        Ok(TcpClients {
            listener,
            clients: Vec::new(),
            encoder: Encoder::new(system_id, component_id),
            stats: LinkStats::default(),
            closed_rx: DecodeStats::default(),
        })
    }

    pub fn local_addr(&self) -> io::Result<SocketAddr> {
        self.listener.local_addr()
    }

    /// The clients connected now.
    #[cfg(test)]
    fn clients(&self) -> usize {
        self.clients.len()
    }

    /// Counters over every connection so far.
    pub fn stats(&self) -> LinkStats {
        let mut rx = self.closed_rx;
        for c in &self.clients {
            rx.add(c.decoder.stats());
        }
        LinkStats { rx, ..self.stats }
    }

    /// Accepts new clients, reads every client's bytes into frames (with
    /// its address), writes what is queued and drops the clients that
    /// closed or stopped reading. Never blocks.
    pub fn poll(&mut self, out: &mut Vec<(SocketAddr, Frame)>) -> io::Result<()> {
        loop {
            match self.listener.accept() {
                Ok((stream, peer)) => {
                    if self.clients.len() >= MAX_CLIENTS {
                        tracing::warn!("MAVLink TCP client {peer} refused: {MAX_CLIENTS} served");
                        continue;
                    }
                    stream.set_nonblocking(true)?;
                    stream.set_nodelay(true)?;
                    tracing::info!("MAVLink TCP client {peer} connected");
                    self.stats.connections += 1;
                    self.clients.push(Client {
                        stream,
                        peer,
                        decoder: Decoder::new(),
                        pending: Vec::new(),
                        gone: false,
                    });
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        io::ErrorKind::WouldBlock | io::ErrorKind::ConnectionAborted
                    ) =>
                {
                    break;
                }
                Err(e) => return Err(e),
            }
        }
        for c in &mut self.clients {
            while !c.gone {
                match c.decoder.read_from(&mut c.stream) {
                    Ok(0) => c.gone = true,
                    Ok(_) => {
                        let peer = c.peer;
                        out.extend(
                            std::iter::from_fn(|| c.decoder.next_frame()).map(|f| (peer, f)),
                        );
                    }
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(_) => c.gone = true,
                }
            }
            flush(c);
        }
        self.drop_gone();
        Ok(())
    }

    /// Queues `message` for every client and writes as much as each takes;
    /// the frame, for the log.
    pub fn send(&mut self, message: &MavMessage) -> RawFrame {
        let frame = self.encoder.encode(message);
        self.queue(&frame);
        frame
    }

    /// A COMMAND_ACK for a command id the dialect does not know, to every
    /// client.
    pub fn send_unknown_command_ack(&mut self, ack: &UnknownCommandAck) -> RawFrame {
        let frame = ack.encode(&self.encoder.next_header());
        self.queue(&frame);
        frame
    }

    fn queue(&mut self, frame: &RawFrame) {
        for c in &mut self.clients {
            if c.pending.len() + frame.len() > MAX_PENDING {
                tracing::info!("MAVLink TCP client {} stopped reading: dropped", c.peer);
                self.stats.send_errors += 1;
                c.gone = true;
                continue;
            }
            c.pending.extend_from_slice(frame);
            self.stats.frames_out += 1;
            self.stats.bytes_out += frame.len() as u64;
            flush(c);
        }
        self.drop_gone();
    }

    fn drop_gone(&mut self) {
        let closed = &mut self.closed_rx;
        self.clients.retain_mut(|c| {
            if c.gone {
                tracing::info!("MAVLink TCP client {} disconnected", c.peer);
                c.decoder.finish(|_| {});
                closed.add(c.decoder.stats());
            }
            !c.gone
        });
    }
}

/// Writes queued bytes until the socket would block; an error marks the
/// client gone.
fn flush(c: &mut Client) {
    let mut written = 0;
    while written < c.pending.len() {
        let Some(rest) = c.pending.get(written..) else {
            break;
        };
        match c.stream.write(rest) {
            Ok(0) => {
                c.gone = true;
                break;
            }
            Ok(n) => written += n,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => break,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(_) => {
                c.gone = true;
                break;
            }
        }
    }
    c.pending.drain(..written.min(c.pending.len()));
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::common::HEARTBEAT_DATA;
    use std::io::Read;
    use std::time::{Duration, Instant};

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA::DEFAULT)
    }

    #[test]
    fn every_client_gets_every_frame_and_is_heard_on_its_own() {
        let mut server = TcpClients::bind("127.0.0.1:0".parse().unwrap(), 1, 1).unwrap();
        let addr = server.local_addr().unwrap();
        let mut a = TcpStream::connect(addr).unwrap();
        let mut b = TcpStream::connect(addr).unwrap();
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(5);
        while server.clients() < 2 && Instant::now() < deadline {
            server.poll(&mut got).unwrap();
        }
        assert_eq!(server.clients(), 2);
        let sent = server.send(&heartbeat());
        for s in [&mut a, &mut b] {
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            let mut buf = vec![0; sent.len()];
            s.read_exact(&mut buf).unwrap();
            assert_eq!(&buf[..], &sent[..]);
        }
        // A frame from b is decoded with b's address; a closing drops a only.
        let from_b = Encoder::new(255, 190).encode(&heartbeat());
        b.write_all(&from_b).unwrap();
        let b_addr = b.local_addr().unwrap();
        drop(a);
        let deadline = Instant::now() + Duration::from_secs(5);
        while (got.is_empty() || server.clients() > 1) && Instant::now() < deadline {
            server.poll(&mut got).unwrap();
        }
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].0, b_addr);
        assert_eq!(server.clients(), 1);
        assert_eq!(server.stats().rx.frames, 1);
        assert_eq!(server.stats().connections, 2);
    }
}
