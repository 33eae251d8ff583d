//! The LCM event log format (`lcm-logger`'s `.lcmlog`; ecosystem.md §1.6 F), and the
//! `file://PATH?mode=r|w&speed=S` provider built on it.
//!
//! An event is `u32 BE 0xEDA1DA01 | i64 event_number | i64 timestamp (µs since the epoch) |
//! i32 channel_len | i32 data_len | channel (no NUL) | data`. The reader checks every length
//! (channels up to [`MAX_LOG_CHANNEL`] bytes, data up to [`MAX_LOG_DATA`]) and, like liblcm's
//! `lcm_eventlog_read_next_event`, skips forward to the next sync word after garbage (counted
//! in [`LogReader::skipped_bytes`]). A truncated last event (a killed logger) ends the log.

use super::transport::{Provider, Received, TransportError};
use std::fs::File;
use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;
use std::time::{Duration, Instant};

/// Sync word of every event.
pub const SYNC: u32 = 0xEDA1_DA01;
/// Longest channel name accepted when reading (bytes).
pub const MAX_LOG_CHANNEL: usize = 1024;
/// Largest event data accepted when reading (bytes).
pub const MAX_LOG_DATA: usize = 256 << 20;

/// One log event.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Event {
    /// Event number (counts from 0 in a file written by `lcm-logger`).
    pub number: i64,
    /// Receive time, µs since the Unix epoch.
    pub timestamp: i64,
    /// Channel.
    pub channel: String,
    /// The message payload.
    pub data: Vec<u8>,
}

/// Microseconds since the Unix epoch, now.
pub fn now_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

/// Writes events.
#[derive(Debug)]
pub struct LogWriter {
    out: BufWriter<File>,
    next: i64,
}

impl LogWriter {
    /// Creates (truncates) `path`.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Ok(Self {
            out: BufWriter::new(File::create(path)?),
            next: 0,
        })
    }

    /// Appends an event with the next event number.
    pub fn write(&mut self, timestamp: i64, channel: &str, data: &[u8]) -> std::io::Result<()> {
        let clen = i32::try_from(channel.len()).map_err(std::io::Error::other)?;
        let dlen = i32::try_from(data.len()).map_err(std::io::Error::other)?;
        self.out.write_all(&SYNC.to_be_bytes())?;
        self.out.write_all(&self.next.to_be_bytes())?;
        self.out.write_all(&timestamp.to_be_bytes())?;
        self.out.write_all(&clen.to_be_bytes())?;
        self.out.write_all(&dlen.to_be_bytes())?;
        self.out.write_all(channel.as_bytes())?;
        self.out.write_all(data)?;
        self.next += 1;
        Ok(())
    }

    /// Flushes to the file.
    pub fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()
    }
}

/// Reads events.
#[derive(Debug)]
pub struct LogReader<R: Read> {
    input: R,
    /// Bytes pushed back (read again before `input`), last first.
    back: Vec<u8>,
    /// Bytes skipped looking for a sync word.
    pub skipped_bytes: u64,
}

impl LogReader<BufReader<File>> {
    /// Opens `path`.
    pub fn open(path: &Path) -> std::io::Result<Self> {
        Ok(Self::new(BufReader::new(File::open(path)?)))
    }
}

impl<R: Read> LogReader<R> {
    /// Reads from `input`.
    pub fn new(input: R) -> Self {
        Self {
            input,
            back: Vec::new(),
            skipped_bytes: 0,
        }
    }

    /// Fills `buf`; `Ok(false)` at the end of the input.
    fn fill(&mut self, buf: &mut [u8]) -> std::io::Result<bool> {
        let mut at = 0;
        while at < buf.len() {
            if let Some(b) = self.back.pop() {
                buf[at] = b;
                at += 1;
                continue;
            }
            match self.input.read(&mut buf[at..]) {
                Ok(0) => return Ok(false),
                Ok(n) => at += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e),
            }
        }
        Ok(true)
    }

    /// The next event into `ev`; `Ok(false)` at the end of the log (or a truncated last event).
    pub fn next_into(&mut self, ev: &mut Event) -> std::io::Result<bool> {
        loop {
            let mut word = [0u8; 4];
            if !self.fill(&mut word)? {
                return Ok(false);
            }
            while u32::from_be_bytes(word) != SYNC {
                let mut b = [0u8; 1];
                if !self.fill(&mut b)? {
                    return Ok(false);
                }
                word = [word[1], word[2], word[3], b[0]];
                self.skipped_bytes += 1;
            }
            let mut h = [0u8; 24];
            if !self.fill(&mut h)? {
                return Ok(false);
            }
            let be64 = |a: usize| i64::from_be_bytes(h[a..a + 8].try_into().unwrap_or_default());
            let be32 = |a: usize| i32::from_be_bytes(h[a..a + 4].try_into().unwrap_or_default());
            let (number, timestamp, clen, dlen) = (be64(0), be64(8), be32(16), be32(20));
            let clen = usize::try_from(clen).ok().filter(|&c| c <= MAX_LOG_CHANNEL);
            let dlen = usize::try_from(dlen).ok().filter(|&d| d <= MAX_LOG_DATA);
            let (Some(clen), Some(dlen)) = (clen, dlen) else {
                // Not an event after all: search again right after this sync word (it cannot
                // overlap a shifted copy of itself).
                self.back.extend(h.iter().rev());
                self.skipped_bytes += 4;
                continue;
            };
            let mut channel = vec![0u8; clen];
            if !self.fill(&mut channel)? {
                return Ok(false);
            }
            // Grown as the bytes arrive, so a bogus length in a short file allocates little.
            ev.data.clear();
            while ev.data.len() < dlen {
                let old = ev.data.len();
                ev.data.resize(old + (dlen - old).min(1 << 16), 0);
                if !self.fill(&mut ev.data[old..])? {
                    return Ok(false);
                }
            }
            ev.number = number;
            ev.timestamp = timestamp;
            ev.channel = String::from_utf8_lossy(&channel).into_owned();
            return Ok(true);
        }
    }

    /// The next event, if any.
    pub fn next_event(&mut self) -> std::io::Result<Option<Event>> {
        let mut ev = Event::default();
        Ok(self.next_into(&mut ev)?.then_some(ev))
    }
}

/// `file://` provider: `mode=w` records what is published; `mode=r` plays a log back, paced
/// by its timestamps at `speed` (default 1; 0 = as fast as possible).
#[derive(Debug)]
pub enum LogFile {
    /// Recording.
    Write(LogWriter),
    /// Playing back.
    Read {
        /// The log.
        reader: LogReader<BufReader<File>>,
        /// Playback speed.
        speed: f64,
        /// (first event's timestamp, wall time it was played).
        start: Option<(i64, Instant)>,
        /// Read ahead, not yet due.
        pending: Option<Event>,
    },
}

impl Provider for LogFile {
    fn publish(&mut self, channel: &str, data: &[u8]) -> Result<(), TransportError> {
        match self {
            LogFile::Write(w) => w
                .write(now_utime(), channel, data)
                .and_then(|()| w.flush())
                .map_err(TransportError::Io),
            LogFile::Read { .. } => Err(TransportError::ReadOnly),
        }
    }

    fn recv(&mut self, timeout: Duration, out: &mut Received) -> Result<bool, TransportError> {
        match self {
            LogFile::Write(_) => {
                std::thread::sleep(timeout);
                Ok(false)
            }
            LogFile::Read {
                reader,
                speed,
                start,
                pending,
            } => {
                if pending.is_none() {
                    *pending = reader.next_event().map_err(TransportError::Io)?;
                }
                let Some(ev) = pending.as_ref() else {
                    std::thread::sleep(timeout);
                    return Ok(false);
                };
                let (t0, w0) = *start.get_or_insert((ev.timestamp, Instant::now()));
                if *speed > 0.0 {
                    let due = Duration::from_secs_f64(
                        ((ev.timestamp - t0) as f64 * 1e-6 / *speed).max(0.0),
                    );
                    let wait = (w0 + due).saturating_duration_since(Instant::now());
                    if wait > timeout {
                        std::thread::sleep(timeout);
                        return Ok(false);
                    }
                    std::thread::sleep(wait);
                }
                let Some(ev) = pending.take() else {
                    return Ok(false);
                };
                out.channel = ev.channel;
                out.data = ev.data;
                Ok(true)
            }
        }
    }
}
