//! LCM providers behind one handle, [`Lcm`], chosen by URL as in liblcm (ecosystem.md §1.1):
//!
//! | URL | provider |
//! |---|---|
//! | `udpm://239.255.76.67:7667?ttl=0&recv_buf_size=B` | [`Udpm`](super::udpm::Udpm), UDP multicast |
//! | `memq://` or `memq://NAME` | [`Memq`], in-process |
//! | `file:///path.lcmlog?mode=w` / `?mode=r&speed=S` | [`LogFile`](super::lcmlog::LogFile) |
//!
//! `memq://NAME` differs from liblcm's `memq://` in one way: every [`Lcm`] of the same process
//! opened with the same name shares one bus (liblcm's memq reaches only the instance itself),
//! so a simulator and a controller in one process can talk, as in the integration tests. Each
//! subscriber's queue is bounded ([`MEMQ_CAPACITY`]); a full queue drops (and counts) messages,
//! as a full socket buffer would.

use super::lcmlog::{LogFile, LogReader, LogWriter};
use super::types::LcmMessage;
use super::udpm::{Udpm, UdpmOptions};
use std::collections::HashMap;
use std::sync::mpsc::{self, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

/// A transport failure.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum TransportError {
    /// The provider URL cannot be used.
    #[error("bad LCM URL: {0}")]
    Url(String),
    /// Socket or file I/O.
    #[error("LCM I/O: {0}")]
    Io(#[from] std::io::Error),
    /// Multicast is not available (no route, no permission).
    #[error("UDP multicast unavailable: {0} (on one host, add a route: ip route add 224.0.0.0/4 dev lo)")]
    Multicast(String),
    /// A channel name the protocol cannot carry.
    #[error("bad channel name `{0}` (at most 63 bytes, no NUL)")]
    Channel(String),
    /// A message too large for the protocol.
    #[error("message of {0} bytes is too large for LCM UDP multicast")]
    TooLarge(usize),
    /// Publishing on a log opened for reading.
    #[error("cannot publish on a log opened for playback")]
    ReadOnly,
    /// A message could not be encoded.
    #[error("encoding: {0}")]
    Encode(#[from] super::codec::EncodeError),
}

/// A received message (channel and payload); reused between receives.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Received {
    /// Channel.
    pub channel: String,
    /// Payload (the encoded message).
    pub data: Vec<u8>,
}

/// One provider.
pub trait Provider: Send {
    /// Publishes `data` on `channel`.
    fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), TransportError>;
    /// Waits at most `timeout` (zero: only polls) for the next message, into `out`;
    /// `Ok(false)` if none came.
    fn recv(&mut self, timeout: Duration, out: &mut Received) -> Result<bool, TransportError>;
    /// Messages or datagrams dropped by the provider (malformed, queue full).
    fn dropped(&self) -> u64 {
        0
    }
}

/// Largest number of messages waiting in one `memq` subscriber's queue.
pub const MEMQ_CAPACITY: usize = 4096;

type Bus = Arc<Mutex<Vec<SyncSender<(Arc<str>, Arc<[u8]>)>>>>;

fn bus(name: &str) -> Bus {
    static BUSES: OnceLock<Mutex<HashMap<String, Bus>>> = OnceLock::new();
    let mut map = BUSES
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|e| e.into_inner());
    map.entry(name.to_string()).or_default().clone()
}

/// The in-process provider.
#[derive(Debug)]
pub struct Memq {
    bus: Bus,
    rx: Receiver<(Arc<str>, Arc<[u8]>)>,
    dropped: Arc<std::sync::atomic::AtomicU64>,
}

impl Memq {
    /// Joins the bus `name`.
    pub fn open(name: &str) -> Self {
        let bus = bus(name);
        let (tx, rx) = mpsc::sync_channel(MEMQ_CAPACITY);
        bus.lock().unwrap_or_else(|e| e.into_inner()).push(tx);
        Self {
            bus,
            rx,
            dropped: Default::default(),
        }
    }
}

impl Provider for Memq {
    fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), TransportError> {
        let msg: (Arc<str>, Arc<[u8]>) = (channel.into(), data.into());
        let mut subs = self.bus.lock().unwrap_or_else(|e| e.into_inner());
        subs.retain(|tx| match tx.try_send(msg.clone()) {
            Ok(()) => true,
            Err(TrySendError::Full(_)) => {
                self.dropped
                    .fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                true
            }
            Err(TrySendError::Disconnected(_)) => false,
        });
        Ok(())
    }

    fn recv(&mut self, timeout: Duration, out: &mut Received) -> Result<bool, TransportError> {
        let got = if timeout.is_zero() {
            self.rx.try_recv().ok()
        } else {
            self.rx.recv_timeout(timeout).ok()
        };
        Ok(got.is_some_and(|(c, d)| {
            out.channel.clear();
            out.channel.push_str(&c);
            out.data.clear();
            out.data.extend_from_slice(&d);
            true
        }))
    }

    fn dropped(&self) -> u64 {
        self.dropped.load(std::sync::atomic::Ordering::Relaxed)
    }
}

/// A parsed provider URL.
#[derive(Debug, Clone, PartialEq)]
pub enum Url {
    /// `udpm://`
    Udpm(UdpmOptions),
    /// `memq://NAME`
    Memq(String),
    /// `file://PATH?mode=..&speed=..`
    File {
        /// The log file.
        path: std::path::PathBuf,
        /// Opened for writing (`mode=w`) or playback (`mode=r`, the default).
        write: bool,
        /// Playback speed (0: as fast as possible).
        speed: f64,
    },
}

fn query(q: Option<&str>) -> Result<Vec<(&str, &str)>, TransportError> {
    let Some(q) = q else { return Ok(Vec::new()) };
    q.split('&')
        .filter(|kv| !kv.is_empty())
        .map(|kv| {
            kv.split_once('=')
                .ok_or_else(|| TransportError::Url(format!("option `{kv}` has no `=`")))
        })
        .collect()
}

impl Url {
    /// Parses a provider URL.
    pub fn parse(url: &str) -> Result<Self, TransportError> {
        let bad = |m: String| TransportError::Url(format!("`{url}`: {m}"));
        let (scheme, rest) = url
            .split_once("://")
            .ok_or_else(|| bad("expected udpm://, memq:// or file://".into()))?;
        let (target, q) = match rest.split_once('?') {
            Some((t, q)) => (t, Some(q)),
            None => (rest, None),
        };
        let opts = query(q)?;
        let number = |k: &str, v: &str| -> Result<f64, TransportError> {
            v.parse::<f64>()
                .ok()
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| bad(format!("option {k}={v} is not a number >= 0")))
        };
        match scheme {
            "udpm" => {
                let mut o = UdpmOptions::default();
                if !target.is_empty() {
                    let (a, p) = target
                        .rsplit_once(':')
                        .ok_or_else(|| bad("expected ADDR:PORT".into()))?;
                    o.group = a
                        .parse()
                        .map_err(|_| bad(format!("`{a}` is not an IPv4 address")))?;
                    o.port = p.parse().map_err(|_| bad(format!("`{p}` is not a port")))?;
                }
                for (k, v) in opts {
                    match k {
                        "ttl" => {
                            o.ttl = v
                                .parse()
                                .ok()
                                .filter(|t| *t <= 255)
                                .ok_or_else(|| bad(format!("ttl={v} is not 0..255")))?
                        }
                        "recv_buf_size" => o.recv_buf_size = Some(number(k, v)? as usize),
                        _ => return Err(bad(format!("unknown option `{k}` (ttl, recv_buf_size)"))),
                    }
                }
                if !o.group.is_multicast() {
                    return Err(bad(format!("{} is not a multicast address", o.group)));
                }
                Ok(Url::Udpm(o))
            }
            "memq" => {
                if let Some((k, _)) = opts.first() {
                    return Err(bad(format!("memq takes no options (got `{k}`)")));
                }
                Ok(Url::Memq(target.to_string()))
            }
            "file" => {
                if target.is_empty() {
                    return Err(bad("no file path".into()));
                }
                let (mut write, mut speed) = (false, 1.0);
                for (k, v) in opts {
                    match (k, v) {
                        ("mode", "w") => write = true,
                        ("mode", "r") => write = false,
                        ("mode", _) => return Err(bad(format!("mode={v} (r or w)"))),
                        ("speed", _) => speed = number(k, v)?,
                        _ => return Err(bad(format!("unknown option `{k}` (mode, speed)"))),
                    }
                }
                Ok(Url::File {
                    path: target.into(),
                    write,
                    speed,
                })
            }
            other => Err(bad(format!(
                "unknown provider `{other}` (udpm, memq, file)"
            ))),
        }
    }
}

/// An LCM instance: publish and receive on one provider.
pub struct Lcm {
    provider: Box<dyn Provider>,
    url: String,
    buf: Vec<u8>,
}

impl std::fmt::Debug for Lcm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Lcm").field("url", &self.url).finish()
    }
}

impl Lcm {
    /// Opens the provider named by `url`.
    pub fn new(url: &str) -> Result<Self, TransportError> {
        let provider: Box<dyn Provider> = match Url::parse(url)? {
            Url::Udpm(o) => Box::new(Udpm::open(&o)?),
            Url::Memq(name) => Box::new(Memq::open(&name)),
            Url::File { path, write, speed } => Box::new(if write {
                LogFile::Write(LogWriter::create(&path)?)
            } else {
                LogFile::Read {
                    reader: LogReader::open(&path)?,
                    speed,
                    start: None,
                    pending: None,
                }
            }),
        };
        Ok(Self {
            provider,
            url: url.to_string(),
            buf: Vec::new(),
        })
    }

    /// The URL it was opened with.
    pub fn url(&self) -> &str {
        &self.url
    }

    /// Publishes a raw payload.
    pub fn publish_raw(&mut self, channel: &str, data: &[u8]) -> Result<(), TransportError> {
        self.provider.publish(channel, data)
    }

    /// Encodes and publishes a message.
    pub fn publish<M: LcmMessage>(&mut self, channel: &str, msg: &M) -> Result<(), TransportError> {
        self.buf.clear();
        msg.encode_into(&mut self.buf)?;
        self.provider.publish(channel, &self.buf)
    }

    /// Waits at most `timeout` for the next message (zero: poll).
    pub fn recv(&mut self, timeout: Duration, out: &mut Received) -> Result<bool, TransportError> {
        self.provider.recv(timeout, out)
    }

    /// Messages or datagrams the provider dropped.
    pub fn dropped(&self) -> u64 {
        self.provider.dropped()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_parse_with_defaults_and_refuse_unknown_options() {
        let Url::Udpm(o) = Url::parse("udpm://239.255.76.67:7667?ttl=0").unwrap() else {
            panic!()
        };
        assert_eq!((o.port, o.ttl), (7667, 0));
        assert!(matches!(
            Url::parse("udpm://239.255.76.67:7667?tll=1"),
            Err(TransportError::Url(_))
        ));
        assert!(Url::parse("udpm://10.0.0.1:7667").is_err());
        assert_eq!(Url::parse("memq://a").unwrap(), Url::Memq("a".into()));
        assert!(matches!(
            Url::parse("file:///tmp/x.lcmlog?mode=w").unwrap(),
            Url::File { write: true, .. }
        ));
        assert!(Url::parse("tcpq://x").is_err());
    }

    #[test]
    fn memq_instances_of_one_name_share_a_bus() {
        let mut a = Lcm::new("memq://unit_share").unwrap();
        let mut b = Lcm::new("memq://unit_share").unwrap();
        a.publish_raw("C", b"xyz").unwrap();
        let mut r = Received::default();
        assert!(b.recv(Duration::from_millis(100), &mut r).unwrap());
        assert_eq!((r.channel.as_str(), r.data.as_slice()), ("C", &b"xyz"[..]));
        // The publisher receives its own message too, as with udpm.
        assert!(a.recv(Duration::ZERO, &mut r).unwrap());
        assert!(!b.recv(Duration::ZERO, &mut r).unwrap());
    }
}
