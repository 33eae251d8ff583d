//! LCM's UDP multicast provider (`udpm://ADDR:PORT?ttl=N&recv_buf_size=B`): datagram framing
//! and fragment reassembly as in lcm-proj/lcm:docs/content/udp-multicast-protocol.md and
//! ecosystem.md §1.2-1.3, §1.8.
//!
//! - Short message (`LC02`): `u32 magic | u32 seq | channel | NUL | payload`, for datagrams of
//!   up to [`MAX_DATAGRAM`] = 65,507 bytes (what liblcm 1.5.3 does; not the 1400 B of old docs).
//! - Fragmented (`LC03`): `u32 magic | u32 seq | u32 payload_size | u32 fragment_offset |
//!   u16 fragment_number | u16 n_fragments`, then (fragment 0 only) `channel NUL`, then payload
//!   bytes. Fragments of a message fill datagrams to 65,507 bytes.
//! - Short messages and fragments share one sequence counter per publisher.
//! - The [`Reassembler`] keys partial messages by (sender address); a fragment with a new
//!   sequence number from the same sender drops the older partial, as liblcm does. Memory is
//!   bounded: a message over [`Reassembler::max_message`] is refused, and at most
//!   [`Reassembler::max_senders`] partials are kept (the least recently used is dropped).
//! - Channel names over 63 bytes are refused on send and dropped on receive
//!   (`LCM_MAX_CHANNEL_NAME_LENGTH`).
//!
//! Sockets (socket2): the receiver binds `0.0.0.0:PORT` with `SO_REUSEADDR` and `SO_REUSEPORT`
//! (so several processes on one host receive the same group) and joins the group; the sender
//! sets the multicast TTL and loopback (a process receives its own messages, as with liblcm).
//! As liblcm (lcm-proj/lcm:lcm/lcm_udpm.c), it leaves `IP_MULTICAST_IF` alone, so the
//! multicast route picks the interface: `ttl=0` keeps the datagrams on the host (the kernel
//! loops them back and does not transmit them). Pinning the interface to 127.0.0.1 for `ttl=0`,
//! as this provider once did, made `ctl` deaf to itself and unheard by liblcm processes on a
//! host whose multicast route is a real NIC (the receivers' memberships are on that NIC).

use super::transport::{Provider, Received, TransportError};
use socket2::{Domain, Protocol, SockAddr, Socket, Type};
use std::collections::HashMap;
use std::net::{Ipv4Addr, SocketAddr, SocketAddrV4, UdpSocket};
use std::time::Duration;

/// `LC02`
pub const MAGIC_SHORT: u32 = 0x4C43_3032;
/// `LC03`
pub const MAGIC_FRAGMENT: u32 = 0x4C43_3033;
/// Largest UDP payload over IPv4 (65,535 − 8 − 20).
pub const MAX_DATAGRAM: usize = 65_507;
/// Longest channel name (bytes), `LCM_MAX_CHANNEL_NAME_LENGTH`.
pub const MAX_CHANNEL: usize = 63;
const FRAGMENT_HEADER: usize = 20;
/// Receive buffer requested when the URL gives none (bytes).
pub const DEFAULT_RECV_BUF: usize = 4 << 20;

/// Why a datagram was dropped.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum FrameError {
    /// Too short for its header.
    #[error("datagram of {0} bytes is shorter than its header")]
    Short(usize),
    /// Neither `LC02` nor `LC03`.
    #[error("unknown magic {0:#010x}")]
    Magic(u32),
    /// The channel name is not NUL-terminated within the datagram or the name limit.
    #[error("channel name not NUL-terminated within {MAX_CHANNEL} bytes")]
    Channel,
    /// The channel name is not UTF-8.
    #[error("channel name is not UTF-8")]
    ChannelUtf8,
    /// Fragment header fields do not describe a valid fragment.
    #[error("bad fragment: {0}")]
    Fragment(&'static str),
    /// The whole message would exceed the reassembler's limit.
    #[error("message of {size} bytes exceeds the limit of {limit} bytes")]
    TooLarge {
        /// Announced payload size.
        size: usize,
        /// The limit.
        limit: usize,
    },
    /// A fragment disagrees with earlier fragments of the same message.
    #[error("fragment disagrees with the message it belongs to")]
    Mismatch,
}

fn be32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

fn be16(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}

/// Splits a message into the datagrams liblcm would send: one `LC02` datagram if it fits in
/// [`MAX_DATAGRAM`], else `LC03` fragments. Each datagram is passed to `send`.
pub fn frame(
    seq: u32,
    channel: &str,
    payload: &[u8],
    mut send: impl FnMut(&[u8]) -> std::io::Result<()>,
) -> Result<(), TransportError> {
    if channel.len() > MAX_CHANNEL || channel.as_bytes().contains(&0) {
        return Err(TransportError::Channel(channel.to_string()));
    }
    let short_len = 8 + channel.len() + 1 + payload.len();
    let mut buf = Vec::with_capacity(short_len.min(MAX_DATAGRAM));
    if short_len <= MAX_DATAGRAM {
        buf.extend_from_slice(&MAGIC_SHORT.to_be_bytes());
        buf.extend_from_slice(&seq.to_be_bytes());
        buf.extend_from_slice(channel.as_bytes());
        buf.push(0);
        buf.extend_from_slice(payload);
        return send(&buf).map_err(TransportError::Io);
    }
    let first = MAX_DATAGRAM - FRAGMENT_HEADER - channel.len() - 1;
    let rest = MAX_DATAGRAM - FRAGMENT_HEADER;
    let n = 1 + (payload.len() - first).div_ceil(rest);
    let n_frags = u16::try_from(n).map_err(|_| TransportError::TooLarge(payload.len()))?;
    let size = u32::try_from(payload.len()).map_err(|_| TransportError::TooLarge(payload.len()))?;
    let mut offset = 0usize;
    for k in 0..n_frags {
        let len = if k == 0 { first } else { rest }.min(payload.len() - offset);
        buf.clear();
        buf.extend_from_slice(&MAGIC_FRAGMENT.to_be_bytes());
        buf.extend_from_slice(&seq.to_be_bytes());
        buf.extend_from_slice(&size.to_be_bytes());
        buf.extend_from_slice(&(offset as u32).to_be_bytes());
        buf.extend_from_slice(&k.to_be_bytes());
        buf.extend_from_slice(&n_frags.to_be_bytes());
        if k == 0 {
            buf.extend_from_slice(channel.as_bytes());
            buf.push(0);
        }
        buf.extend_from_slice(&payload[offset..offset + len]);
        send(&buf).map_err(TransportError::Io)?;
        offset += len;
    }
    Ok(())
}

fn channel_at(b: &[u8], at: usize) -> Result<(&str, usize), FrameError> {
    let tail = &b[at..];
    let nul = tail
        .iter()
        .take(MAX_CHANNEL + 1)
        .position(|&c| c == 0)
        .ok_or(FrameError::Channel)?;
    let name = std::str::from_utf8(&tail[..nul]).map_err(|_| FrameError::ChannelUtf8)?;
    Ok((name, at + nul + 1))
}

#[derive(Debug)]
struct Partial {
    seq: u32,
    channel: String,
    data: Vec<u8>,
    n_frags: u16,
    got: Vec<bool>,
    n_got: u16,
    last_used: u64,
}

/// Reassembles `LC03` fragments and unpacks `LC02` datagrams; never panics on any input.
#[derive(Debug)]
pub struct Reassembler {
    partials: HashMap<SocketAddr, Partial>,
    /// Largest message accepted (bytes of payload).
    pub max_message: usize,
    /// Most senders with a partial message at a time.
    pub max_senders: usize,
    clock: u64,
    /// Partial messages dropped (superseded by a new sequence number or evicted).
    pub dropped_partials: u64,
}

impl Default for Reassembler {
    fn default() -> Self {
        Self {
            partials: HashMap::new(),
            max_message: 64 << 20,
            max_senders: 16,
            clock: 0,
            dropped_partials: 0,
        }
    }
}

impl Reassembler {
    /// Bytes held in partial messages.
    pub fn buffered_bytes(&self) -> usize {
        self.partials.values().map(|p| p.data.capacity()).sum()
    }

    /// Takes one datagram from `from`. Returns `Ok(true)` with `out` filled when a message is
    /// complete, `Ok(false)` for a fragment of an incomplete one, and an error for a malformed
    /// datagram (which is dropped).
    pub fn push(
        &mut self,
        from: SocketAddr,
        d: &[u8],
        out: &mut Received,
    ) -> Result<bool, FrameError> {
        if d.len() < 8 {
            return Err(FrameError::Short(d.len()));
        }
        self.clock += 1;
        match be32(d, 0) {
            MAGIC_SHORT => {
                let (name, at) = channel_at(d, 8)?;
                out.channel.clear();
                out.channel.push_str(name);
                out.data.clear();
                out.data.extend_from_slice(&d[at..]);
                Ok(true)
            }
            MAGIC_FRAGMENT => self.fragment(from, d, out),
            m => Err(FrameError::Magic(m)),
        }
    }

    fn fragment(
        &mut self,
        from: SocketAddr,
        d: &[u8],
        out: &mut Received,
    ) -> Result<bool, FrameError> {
        if d.len() < FRAGMENT_HEADER {
            return Err(FrameError::Short(d.len()));
        }
        let seq = be32(d, 4);
        let size = be32(d, 8) as usize;
        let offset = be32(d, 12) as usize;
        let k = be16(d, 16);
        let n = be16(d, 18);
        if n == 0 || k >= n {
            return Err(FrameError::Fragment("fragment number out of range"));
        }
        if size > self.max_message {
            return Err(FrameError::TooLarge {
                size,
                limit: self.max_message,
            });
        }
        let (channel, data_at) = if k == 0 {
            let (c, at) = channel_at(d, FRAGMENT_HEADER)?;
            (Some(c), at)
        } else {
            (None, FRAGMENT_HEADER)
        };
        let chunk = &d[data_at..];
        if offset.checked_add(chunk.len()).is_none_or(|end| end > size) {
            return Err(FrameError::Fragment("data beyond the payload size"));
        }
        // A new sequence number from this sender drops its older partial message.
        let stale = self
            .partials
            .get(&from)
            .is_some_and(|p| p.seq != seq || p.data.len() != size || p.n_frags != n);
        if stale {
            let p = self.partials.remove(&from);
            if p.is_some_and(|p| p.seq == seq) {
                self.dropped_partials += 1;
                return Err(FrameError::Mismatch);
            }
            self.dropped_partials += 1;
        }
        if !self.partials.contains_key(&from) {
            if self.partials.len() >= self.max_senders {
                if let Some(oldest) = self
                    .partials
                    .iter()
                    .min_by_key(|(_, p)| p.last_used)
                    .map(|(a, _)| *a)
                {
                    self.partials.remove(&oldest);
                    self.dropped_partials += 1;
                }
            }
            self.partials.insert(
                from,
                Partial {
                    seq,
                    channel: String::new(),
                    data: vec![0; size],
                    n_frags: n,
                    got: vec![false; n as usize],
                    n_got: 0,
                    last_used: self.clock,
                },
            );
        }
        let Some(p) = self.partials.get_mut(&from) else {
            return Err(FrameError::Mismatch);
        };
        p.last_used = self.clock;
        if p.got[k as usize] {
            return Ok(false); // a duplicate
        }
        p.got[k as usize] = true;
        p.n_got += 1;
        if let Some(c) = channel {
            p.channel.push_str(c);
        }
        p.data[offset..offset + chunk.len()].copy_from_slice(chunk);
        if p.n_got < p.n_frags {
            return Ok(false);
        }
        let Some(p) = self.partials.remove(&from) else {
            return Err(FrameError::Mismatch);
        };
        out.channel.clear();
        out.channel.push_str(&p.channel);
        out.data.clear();
        out.data.extend_from_slice(&p.data);
        Ok(true)
    }
}

/// Options of a `udpm://` URL.
#[derive(Debug, Clone, PartialEq)]
pub struct UdpmOptions {
    /// Multicast group.
    pub group: Ipv4Addr,
    /// Port.
    pub port: u16,
    /// Multicast TTL (0: this host only).
    pub ttl: u32,
    /// Receive buffer size (bytes), if given.
    pub recv_buf_size: Option<usize>,
}

impl Default for UdpmOptions {
    fn default() -> Self {
        Self {
            group: Ipv4Addr::new(239, 255, 76, 67),
            port: 7667,
            ttl: 0,
            recv_buf_size: None,
        }
    }
}

/// The UDP multicast provider.
#[derive(Debug)]
pub struct Udpm {
    send: UdpSocket,
    recv: UdpSocket,
    dest: SocketAddrV4,
    seq: u32,
    reassembler: Reassembler,
    buf: Vec<u8>,
    timeout: Option<Duration>,
    /// Datagrams dropped as malformed.
    pub bad_datagrams: u64,
}

impl Udpm {
    /// Opens the sockets for `o`.
    pub fn open(o: &UdpmOptions) -> Result<Self, TransportError> {
        let io = TransportError::Io;
        if !o.group.is_multicast() {
            return Err(TransportError::Url(format!(
                "{} is not a multicast address",
                o.group
            )));
        }
        let r = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP)).map_err(io)?;
        r.set_reuse_address(true).map_err(io)?;
        #[cfg(unix)]
        r.set_reuse_port(true).map_err(io)?;
        // A few fragmented messages must fit while the receiver is busy; the kernel caps the
        // default request at net.core.rmem_max.
        match o.recv_buf_size {
            Some(b) => r.set_recv_buffer_size(b).map_err(io)?,
            None => {
                let _ = r.set_recv_buffer_size(DEFAULT_RECV_BUF);
            }
        }
        let bind = SocketAddrV4::new(Ipv4Addr::UNSPECIFIED, o.port);
        r.bind(&SockAddr::from(bind)).map_err(io)?;
        r.join_multicast_v4(&o.group, &Ipv4Addr::UNSPECIFIED)
            .or_else(|_| r.join_multicast_v4(&o.group, &Ipv4Addr::LOCALHOST))
            .map_err(|e| TransportError::Multicast(format!("joining {}: {e}", o.group)))?;
        let s = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP)).map_err(io)?;
        s.set_multicast_ttl_v4(o.ttl).map_err(io)?;
        s.set_multicast_loop_v4(true).map_err(io)?;
        s.set_send_buffer_size(4 * MAX_DATAGRAM).map_err(io)?;
        let dest = SocketAddrV4::new(o.group, o.port);
        let send: UdpSocket = s.into();
        let recv: UdpSocket = r.into();
        // liblcm's self-test: a provider that cannot send to the group is not usable.
        send.send_to(&[], dest)
            .map_err(|e| TransportError::Multicast(format!("sending to {dest}: {e}")))?;
        Ok(Self {
            send,
            recv,
            dest,
            seq: 0,
            reassembler: Reassembler::default(),
            buf: vec![0; MAX_DATAGRAM + 1],
            // Unknown: the first recv sets the mode (a fresh socket blocks without a timeout,
            // so caching it as non-blocking made a zero-timeout poll block for a datagram).
            timeout: None,
            bad_datagrams: 0,
        })
    }

    fn set_timeout(&mut self, t: Duration) -> std::io::Result<()> {
        let want = if t.is_zero() { None } else { Some(t) };
        if self.timeout != Some(want.unwrap_or(Duration::ZERO)) {
            match want {
                None => self.recv.set_nonblocking(true)?,
                Some(t) => {
                    self.recv.set_nonblocking(false)?;
                    self.recv.set_read_timeout(Some(t))?;
                }
            }
            self.timeout = Some(t);
        }
        Ok(())
    }
}

impl Provider for Udpm {
    fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), TransportError> {
        let seq = self.seq;
        self.seq = self.seq.wrapping_add(1);
        let (sock, dest) = (&self.send, self.dest);
        frame(seq, channel, data, |d| sock.send_to(d, dest).map(|_| ()))
    }

    fn recv(&mut self, timeout: Duration, out: &mut Received) -> Result<bool, TransportError> {
        let deadline = std::time::Instant::now() + timeout;
        loop {
            // Before the deadline block at most until it; after it, poll.
            let left = deadline.saturating_duration_since(std::time::Instant::now());
            self.set_timeout(left).map_err(TransportError::Io)?;
            match self.recv.recv_from(&mut self.buf) {
                Ok((0, _)) => {} // the self-test datagram
                Ok((n, from)) => match self.reassembler.push(from, &self.buf[..n], out) {
                    Ok(true) => return Ok(true),
                    Ok(false) => {}
                    Err(_) => self.bad_datagrams += 1,
                },
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    return Ok(false)
                }
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(TransportError::Io(e)),
            }
        }
    }

    fn dropped(&self) -> u64 {
        self.bad_datagrams
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// liblcm sets no `IP_MULTICAST_IF`, for any ttl: the route decides. A provider that pins
    /// it (to 127.0.0.1 for ttl=0) is heard by no liblcm receiver on a host whose multicast
    /// route is a real NIC.
    #[test]
    fn the_sender_leaves_the_multicast_interface_to_the_route_as_liblcm() {
        let o = UdpmOptions::default();
        let u = match Udpm::open(&o) {
            Ok(u) => u,
            Err(e) => {
                println!("skipped: no multicast route on this host ({e})");
                return;
            }
        };
        let iface = socket2::SockRef::from(&u.send).multicast_if_v4().unwrap();
        assert_eq!(iface, Ipv4Addr::UNSPECIFIED);
        assert_eq!(u.send.multicast_ttl_v4().unwrap(), 0);
        assert!(u.send.multicast_loop_v4().unwrap());
    }

    fn addr() -> SocketAddr {
        "127.0.0.1:5000".parse().unwrap()
    }

    #[test]
    fn short_frame_is_golden_vector_c() {
        let a = hex(
            "bda14c40f46ae55c000000000012d68700000002000000046869700000000005\
                     6b6e6565003ff8000000000000bfd0000000000000",
        );
        let mut got = Vec::new();
        frame(0, "ROBOT_INPUT", &a, |d| {
            got.push(d.to_vec());
            Ok(())
        })
        .unwrap();
        assert_eq!(got.len(), 1);
        assert_eq!(got[0].len(), 73);
        assert_eq!(
            &got[0][..20],
            &hex("4c43303200000000524f424f545f494e50555400")[..]
        );
        let mut r = Reassembler::default();
        let mut out = Received::default();
        assert!(r.push(addr(), &got[0], &mut out).unwrap());
        assert_eq!(out.channel, "ROBOT_INPUT");
        assert_eq!(out.data, a);
    }

    #[test]
    fn fragments_match_liblcm_sizes_and_reassemble_in_any_order() {
        let payload: Vec<u8> = (0..88_910u32).map(|i| (i * 7 % 251) as u8).collect();
        let mut frags = Vec::new();
        frame(9, "BIG", &payload, |d| {
            frags.push(d.to_vec());
            Ok(())
        })
        .unwrap();
        assert_eq!(frags.len(), 2);
        assert_eq!(frags[0].len(), 65_507);
        assert_eq!(frags[1].len(), 23_447);
        assert_eq!(be32(&frags[1], 12), 65_483);
        let mut r = Reassembler::default();
        let mut out = Received::default();
        assert!(!r.push(addr(), &frags[1], &mut out).unwrap());
        assert!(!r.push(addr(), &frags[1], &mut out).unwrap()); // duplicate
        assert!(r.push(addr(), &frags[0], &mut out).unwrap());
        assert_eq!(out.channel, "BIG");
        assert_eq!(out.data, payload);
        assert_eq!(r.buffered_bytes(), 0);
    }

    #[test]
    fn new_sequence_number_drops_the_partial() {
        let payload = vec![1u8; 100_000];
        let mut a = Vec::new();
        frame(1, "X", &payload, |d| {
            a.push(d.to_vec());
            Ok(())
        })
        .unwrap();
        let mut b = Vec::new();
        frame(2, "X", &payload, |d| {
            b.push(d.to_vec());
            Ok(())
        })
        .unwrap();
        let mut r = Reassembler::default();
        let mut out = Received::default();
        assert!(!r.push(addr(), &a[0], &mut out).unwrap());
        assert!(!r.push(addr(), &b[0], &mut out).unwrap());
        assert!(!r.push(addr(), &a[1], &mut out).unwrap()); // old seq: starts a new partial
        assert!(r.dropped_partials >= 1);
    }

    #[test]
    fn long_channel_names_are_refused() {
        let long = "C".repeat(64);
        assert!(frame(0, &long, b"x", |_| Ok(())).is_err());
    }

    pub(crate) fn hex(s: &str) -> Vec<u8> {
        let s: String = s.chars().filter(|c| !c.is_whitespace()).collect();
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }
}
