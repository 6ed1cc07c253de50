//! Rokoko Studio's live stream: UDP datagrams (default port [`DEFAULT_PORT`]) of one JSON
//! packet each, v3 or v2 (decoded as [`crate::glove::rokoko_frame`] decodes a recording's
//! packets), optionally LZ4-frame compressed.
//!
//! Whatever arrives, the receiver's state stays bounded: the newest `capacity` frames and a
//! count of those dropped, and an [`ErrorRecord`] of counts by kind with the last
//! [`KEPT_MESSAGES`] messages. [`RokokoReceiver::poll`] returns within its time budget under a
//! flood (past it by the decoding of one packet at most). An LZ4 packet is refused as soon as
//! it decompresses past [`MAX_DECOMPRESSED`] bytes: a 59 KB packet can expand to 15 MB.

use crate::glove::{Side, check_units, rokoko_frame};
use crate::keypoints::Frame;
use std::collections::VecDeque;
use std::io::Read;
use std::net::{SocketAddr, ToSocketAddrs, UdpSocket};
use std::time::{Duration, Instant};

/// Rokoko Studio's default port for the live stream.
pub const DEFAULT_PORT: u16 = 14043;

/// The most bytes an LZ4 packet may decompress to (Studio's packets of one actor hold a few
/// tens of KB of JSON).
pub const MAX_DECOMPRESSED: usize = 1 << 20;

/// How many of the latest error messages an [`ErrorRecord`] keeps.
pub const KEPT_MESSAGES: usize = 8;

/// The longest error message kept (longer ones are cut), so the record's size is bounded.
const MAX_MESSAGE: usize = 240;

/// The magic number that starts an LZ4 frame.
const LZ4_MAGIC: [u8; 4] = [0x04, 0x22, 0x4d, 0x18];

/// Why a packet gave no frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fault {
    /// An LZ4 frame that does not decompress.
    Lz4,
    /// An LZ4 frame that decompresses past [`MAX_DECOMPRESSED`].
    TooLarge,
    /// Not JSON.
    Json,
    /// JSON, but not a usable hand: no actor, a missing bone, positions not finite or not in
    /// metres.
    Frame,
    /// The socket itself failed.
    Socket,
}

impl Fault {
    /// Every kind, in the order [`ErrorRecord::counts`] lists them.
    pub const ALL: [Fault; 5] = [
        Fault::Lz4,
        Fault::TooLarge,
        Fault::Json,
        Fault::Frame,
        Fault::Socket,
    ];

    /// Its name in reports.
    pub fn name(self) -> &'static str {
        match self {
            Fault::Lz4 => "bad lz4",
            Fault::TooLarge => "too large",
            Fault::Json => "bad json",
            Fault::Frame => "bad frame",
            Fault::Socket => "socket",
        }
    }
}

/// A packet that gave no frame: the kind and what is wrong.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{message}")]
pub struct PacketError {
    /// The kind.
    pub fault: Fault,
    /// What is wrong.
    pub message: String,
}

fn fault(fault: Fault, message: impl Into<String>) -> PacketError {
    PacketError {
        fault,
        message: message.into(),
    }
}

/// Decodes one stream packet, JSON or LZ4-frame-compressed JSON, to its JSON value.
pub fn decode_packet(bytes: &[u8]) -> Result<serde_json::Value, PacketError> {
    let inflated;
    let json = if bytes.starts_with(&LZ4_MAGIC) {
        // One byte past the cap tells a packet at the cap from one beyond it.
        let mut out = Vec::new();
        lz4_flex::frame::FrameDecoder::new(bytes)
            .take(MAX_DECOMPRESSED as u64 + 1)
            .read_to_end(&mut out)
            .map_err(|e| fault(Fault::Lz4, format!("bad LZ4 frame: {e}")))?;
        if out.len() > MAX_DECOMPRESSED {
            return Err(fault(
                Fault::TooLarge,
                format!(
                    "LZ4 packet of {} bytes decompresses past {MAX_DECOMPRESSED} bytes; refused",
                    bytes.len()
                ),
            ));
        }
        inflated = out;
        &inflated[..]
    } else {
        bytes
    };
    serde_json::from_slice(json).map_err(|e| fault(Fault::Json, format!("bad JSON packet: {e}")))
}

/// Decodes one stream packet to the keypoints of `side`'s hand of the first actor (or the one
/// named `actor`), refusing positions that are not finite or not in metres.
pub fn decode_frame(bytes: &[u8], side: Side, actor: Option<&str>) -> Result<Frame, PacketError> {
    let v = decode_packet(bytes)?;
    let f = rokoko_frame(&v, side, actor).map_err(|m| fault(Fault::Frame, m.to_string()))?;
    check_units("packet", std::slice::from_ref(&f)).map_err(|e| fault(Fault::Frame, e.message))?;
    Ok(f)
}

/// Counts of bad packets by kind, with the last few messages: its size is bounded however
/// many arrive.
#[derive(Clone, Debug, Default)]
pub struct ErrorRecord {
    counts: [usize; Fault::ALL.len()],
    last: VecDeque<String>,
}

impl ErrorRecord {
    /// Counts one error (its message cut to a bounded length).
    pub fn add(&mut self, fault: Fault, message: &str) {
        self.counts[fault as usize] += 1;
        if self.last.len() == KEPT_MESSAGES {
            self.last.pop_front();
        }
        let mut m: String = message.chars().take(MAX_MESSAGE).collect();
        if m.len() < message.len() {
            m.push_str("...");
        }
        self.last.push_back(m);
    }

    /// How many errors of one kind.
    pub fn count(&self, fault: Fault) -> usize {
        self.counts[fault as usize]
    }

    /// Every kind with its count, in [`Fault::ALL`]'s order.
    pub fn counts(&self) -> Vec<(Fault, usize)> {
        Fault::ALL.iter().map(|&f| (f, self.count(f))).collect()
    }

    /// How many errors in all.
    pub fn total(&self) -> usize {
        self.counts.iter().sum()
    }

    /// The last messages, oldest first (at most [`KEPT_MESSAGES`]).
    pub fn last(&self) -> impl Iterator<Item = &str> {
        self.last.iter().map(String::as_str)
    }

    /// One line: the counts of the kinds seen and the last message, or "no errors".
    pub fn summary(&self) -> String {
        if self.total() == 0 {
            return "no errors".into();
        }
        let counts: Vec<String> = self
            .counts()
            .into_iter()
            .filter(|&(_, n)| n > 0)
            .map(|(f, n)| format!("{n} {}", f.name()))
            .collect();
        format!(
            "{} (last: {})",
            counts.join(", "),
            self.last.back().map_or("", String::as_str)
        )
    }
}

/// A receiver of Rokoko Studio's live stream, for one hand.
pub struct RokokoReceiver {
    socket: UdpSocket,
    side: Side,
    actor: Option<String>,
    capacity: usize,
    queue: VecDeque<Frame>,
    dropped: usize,
    packets: usize,
    errors: ErrorRecord,
    buf: Vec<u8>,
    /// Whether the socket is in blocking mode (with a read timeout).
    waiting: bool,
}

impl RokokoReceiver {
    /// Listens on `addr` (for example `127.0.0.1:14043`, this machine only, or `0.0.0.0:14043`,
    /// every network; port 0 picks a free one) for `side`'s
    /// hand, keeping the newest `capacity` frames.
    pub fn bind(
        addr: impl ToSocketAddrs,
        side: Side,
        capacity: usize,
    ) -> std::io::Result<RokokoReceiver> {
        let socket = UdpSocket::bind(addr)?;
        socket.set_nonblocking(true)?;
        Ok(RokokoReceiver {
            socket,
            side,
            actor: None,
            capacity: capacity.max(1),
            queue: VecDeque::new(),
            dropped: 0,
            packets: 0,
            errors: ErrorRecord::default(),
            // The largest UDP payload.
            buf: vec![0; 1 << 16],
            waiting: false,
        })
    }

    /// Follows the actor named `name` instead of the first one.
    pub fn with_actor(mut self, name: &str) -> RokokoReceiver {
        self.actor = Some(name.to_string());
        self
    }

    /// The bound address.
    pub fn local_addr(&self) -> std::io::Result<SocketAddr> {
        self.socket.local_addr()
    }

    /// Reads datagrams for at most `budget` (a budget of zero reads none): waits for the
    /// first, then takes those that have already arrived, until none is left or the budget is
    /// spent. Returns how many frames it queued; packets that give no frame are counted in
    /// [`RokokoReceiver::errors`].
    pub fn poll(&mut self, budget: Duration) -> usize {
        // Capped so that the deadline is a representable instant (136 years is no limit).
        let deadline = Instant::now() + budget.min(Duration::from_secs(1 << 32));
        let (mut frames, mut read) = (0, false);
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return frames;
            }
            let mode = if read {
                self.set_waiting(None)
            } else {
                self.set_waiting(Some(left))
            };
            if let Err(e) = mode {
                self.errors.add(Fault::Socket, &e.to_string());
                return frames;
            }
            match self.socket.recv_from(&mut self.buf) {
                Ok((len, from)) => {
                    read = true;
                    self.packets += 1;
                    let side = self.side;
                    match decode_frame(&self.buf[..len], side, self.actor.as_deref()) {
                        Ok(f) => {
                            if self.queue.len() == self.capacity {
                                self.queue.pop_front();
                                self.dropped += 1;
                            }
                            self.queue.push_back(f);
                            frames += 1;
                        }
                        Err(e) => self.errors.add(
                            e.fault,
                            &format!("packet {} from {from}: {}", self.packets, e.message),
                        ),
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return frames;
                }
                Err(e) => {
                    self.errors.add(Fault::Socket, &e.to_string());
                    return frames;
                }
            }
        }
    }

    /// Puts the socket in blocking mode with a read timeout of `wait`, or in non-blocking
    /// mode for `None`, changing it only when needed.
    fn set_waiting(&mut self, wait: Option<Duration>) -> std::io::Result<()> {
        match wait {
            None if self.waiting => {
                self.socket.set_nonblocking(true)?;
                self.waiting = false;
            }
            None => {}
            Some(d) => {
                if !self.waiting {
                    self.socket.set_nonblocking(false)?;
                    self.waiting = true;
                }
                self.socket.set_read_timeout(Some(d))?;
            }
        }
        Ok(())
    }

    /// The oldest queued frame.
    pub fn next_frame(&mut self) -> Option<Frame> {
        self.queue.pop_front()
    }

    /// Every queued frame, oldest first, emptying the queue.
    pub fn drain(&mut self) -> Vec<Frame> {
        self.queue.drain(..).collect()
    }

    /// The newest queued frame, discarding older ones.
    pub fn latest(&mut self) -> Option<Frame> {
        let last = self.queue.pop_back();
        self.dropped += self.queue.len();
        self.queue.clear();
        last
    }

    /// Frames dropped because the queue was full (or skipped by [`RokokoReceiver::latest`]).
    pub fn dropped(&self) -> usize {
        self.dropped
    }

    /// Datagrams received.
    pub fn packets(&self) -> usize {
        self.packets
    }

    /// The packets that gave no frame.
    pub fn errors(&self) -> &ErrorRecord {
        &self.errors
    }
}
