//! Counters a link keeps: what came in (accepted and rejected, by reason),
//! what went out, and what was lost on purpose or by error.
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

use std::fmt;

/// Why received bytes were not accepted as a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Reject {
    /// Bytes before any magic byte (0xFD for MAVLink 2, 0xFE for MAVLink 1).
    Garbage,
    /// A frame header announced more bytes than the datagram or the stream
    /// held before it ended.
    Truncated,
    /// A MAVLink 1 payload whose length is not the message's fixed length.
    BadLength,
    /// MAVLink 2 incompatibility flags we do not implement (signing, or bits
    /// the spec has not assigned): the spec requires such a frame to be dropped.
    UnsupportedFlags,
    /// A message id the common dialect does not define, so there is no
    /// CRC_EXTRA to check the frame with.
    UnknownId,
    /// Checksum mismatch (CRC-16/MCRF4XX over header and payload plus the
    /// message's CRC_EXTRA).
    BadCrc,
    /// A valid frame whose payload does not decode, e.g. an enum value the
    /// dialect does not define.
    BadPayload,
}

impl Reject {
    /// Every reason.
    pub const ALL: [Reject; 7] = [
        Reject::Garbage,
        Reject::Truncated,
        Reject::BadLength,
        Reject::UnsupportedFlags,
        Reject::UnknownId,
        Reject::BadCrc,
        Reject::BadPayload,
    ];

    /// A short snake_case name, for logs and status output.
    pub fn name(self) -> &'static str {
        match self {
            Reject::Garbage => "garbage",
            Reject::Truncated => "truncated",
            Reject::BadLength => "bad_length",
            Reject::UnsupportedFlags => "unsupported_flags",
            Reject::UnknownId => "unknown_id",
            Reject::BadCrc => "bad_crc",
            Reject::BadPayload => "bad_payload",
        }
    }
}

impl fmt::Display for Reject {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What a decoder made of its input.
///
/// Rejections are counted per *discarded run*: the bytes between two accepted
/// frames (or between a frame and the end of a datagram or stream) that did
/// not form a frame count once, under the reason the first of them was
/// rejected for. A corrupted frame therefore counts once, however many false
/// frame starts the decoder tried inside it while resynchronising. Every
/// input byte ends up in exactly one of `frame_bytes` and `discarded_bytes`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DecodeStats {
    /// Frames accepted.
    pub frames: u64,
    /// Bytes of the accepted frames.
    pub frame_bytes: u64,
    /// Bytes that were not part of an accepted frame.
    pub discarded_bytes: u64,
    rejected: [u64; Reject::ALL.len()],
}

impl DecodeStats {
    /// Discarded runs whose first rejection had this reason.
    pub fn rejected(&self, reason: Reject) -> u64 {
        self.rejected.get(reason as usize).copied().unwrap_or(0)
    }

    /// Discarded runs, all reasons together.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.iter().sum()
    }

    /// Adds `other`'s counts to these (a link of several connections, each
    /// with its own decoder).
    pub fn add(&mut self, other: &DecodeStats) {
        self.frames += other.frames;
        self.frame_bytes += other.frame_bytes;
        self.discarded_bytes += other.discarded_bytes;
        for (mine, theirs) in self.rejected.iter_mut().zip(other.rejected) {
            *mine += theirs;
        }
    }

    pub(crate) fn count_rejected(&mut self, reason: Reject) {
        if let Some(count) = self.rejected.get_mut(reason as usize) {
            *count += 1;
        }
    }
}

/// Counters of one link (a UDP endpoint or the simulator's TCP server).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LinkStats {
    /// What the received bytes decoded to.
    pub rx: DecodeStats,
    /// Frames sent: handed to the operating system, one per destination
    /// (UDP), or queued in order on the connection (TCP).
    pub frames_out: u64,
    /// Bytes of those frames.
    pub bytes_out: u64,
    /// Frames the operating system refused, or that could not be queued
    /// because the peer stopped reading.
    pub send_errors: u64,
    /// Received datagrams dropped by the loss injection.
    pub injected_loss_rx: u64,
    /// Frames to send dropped by the loss injection.
    pub injected_loss_tx: u64,
    /// TCP connections accepted.
    pub connections: u64,
    /// Frames not sent because the link's output budget was spent.
    pub rate_limited: u64,
    /// Peers that gave way to a newer one in a full peer table.
    pub peers_evicted: u64,
}

impl LinkStats {
    /// All bytes received, accepted or not.
    pub fn bytes_in(&self) -> u64 {
        self.rx.frame_bytes + self.rx.discarded_bytes
    }
}

/// One line for logs: `frames in 10 (400 B), rejected 3 (bad_crc 2, truncated 1), frames out 12, …`.
impl fmt::Display for LinkStats {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "frames in {} ({} B), rejected {}",
            self.rx.frames,
            self.bytes_in(),
            self.rx.rejected_total()
        )?;
        let reasons: Vec<String> = Reject::ALL
            .iter()
            .filter(|r| self.rx.rejected(**r) > 0)
            .map(|r| format!("{} {}", r.name(), self.rx.rejected(*r)))
            .collect();
        if !reasons.is_empty() {
            write!(f, " ({})", reasons.join(", "))?;
        }
        write!(
            f,
            ", frames out {}, send errors {}",
            self.frames_out, self.send_errors
        )?;
        if self.connections > 0 {
            write!(f, ", connections {}", self.connections)?;
        }
        if self.rate_limited > 0 {
            write!(f, ", held back by the rate limit {}", self.rate_limited)?;
        }
        if self.peers_evicted > 0 {
            write!(f, ", peers evicted {}", self.peers_evicted)?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reasons_index_their_own_counter() {
        let mut s = DecodeStats::default();
        for (i, r) in Reject::ALL.iter().enumerate() {
            for _ in 0..=i {
                s.count_rejected(*r);
            }
        }
        for (i, r) in Reject::ALL.iter().enumerate() {
            assert_eq!(s.rejected(*r), i as u64 + 1, "{r}");
        }
        assert_eq!(s.rejected_total(), (1..=7).sum::<u64>());
    }
}
