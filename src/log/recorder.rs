//! The [`Recorder`]: one MCAP file, typed channel handles, chunk flushing, finish on drop.
//!
//! Writing a message: when a new time step begins and the open chunk is bigger than
//! [`RecorderOptions::chunk_bytes`] or older than [`RecorderOptions::flush_period`] of simulated
//! time, close it first; then encode the message into a reused buffer and hand it to the `mcap`
//! writer (inline or on the writer thread, see `sink.rs`), which appends it to the open chunk in
//! memory. Closing compresses the chunk, writes it whole with its message indexes, and flushes the
//! file buffer to the OS. Chunks hold whole time steps, and their boundaries depend only on the
//! messages and their times, so the same run gives the same bytes.

use std::collections::BTreeMap;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use mcap::records::{MessageHeader, Metadata};

use super::message::Message;
use super::sink::{AttachmentData, Registration, Sink};
use super::LogError;

/// Record overhead of one message in a chunk: opcode, length, channel id, sequence, two times.
const MESSAGE_OVERHEAD: usize = 1 + 8 + 2 + 4 + 8 + 8;

/// Source of recorder ids, so a handle cannot be used with the wrong recorder.
static NEXT_RECORDER_ID: AtomicU64 = AtomicU64::new(1);

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// zstd: about half the size of lz4 on these logs.
    #[default]
    Zstd,
    /// lz4: about twice the size of zstd here, and no faster; for tools without zstd.
    Lz4,
    /// Uncompressed chunks.
    None,
}

/// Settings of a [`Recorder`].
#[derive(Debug, Clone, PartialEq)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// Compression level; 0 = the codec's default (zstd 3). On these logs zstd 1 is both faster
    /// and slightly smaller than zstd 3, hence the default.
    pub compression_level: u32,
    /// Close a chunk, at the next step boundary, once this many uncompressed bytes of messages
    /// are in it (bytes, > 0).
    pub chunk_bytes: u64,
    /// Close a chunk at least this often in simulated time (s, > 0): a killed run loses at most
    /// this much of its end.
    pub flush_period: f64,
    /// Compress and write on a writer thread, so the calling thread only encodes JSON
    /// (compression is most of the per-message cost; `benches/log.rs` measures both). The file's
    /// bytes are the same either way.
    pub background: bool,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self {
            compression: Compression::Zstd,
            compression_level: 1,
            chunk_bytes: 1 << 20,
            flush_period: 1.0,
            background: true,
        }
    }
}

impl RecorderOptions {
    fn validate(&self) -> Result<(), LogError> {
        if self.chunk_bytes == 0 {
            return Err(LogError::Options("chunk_bytes must be > 0".into()));
        }
        if !(self.flush_period.is_finite() && self.flush_period > 0.0) {
            return Err(LogError::Options(format!(
                "flush_period must be a positive number of seconds, got {}",
                self.flush_period
            )));
        }
        Ok(())
    }
}

/// A typed handle to a registered channel: its topic and layout. Pass it to
/// [`Recorder::write`] with data of the kind `M`.
pub struct Channel<M: Message> {
    recorder: u64,
    slot: usize,
    topic: String,
    layout: M::Layout,
    kind: PhantomData<fn() -> M>,
}

impl<M: Message> Channel<M> {
    /// The channel's topic.
    pub fn topic(&self) -> &str {
        &self.topic
    }

    /// The channel's layout (names).
    pub fn layout(&self) -> &M::Layout {
        &self.layout
    }
}

impl<M: Message> std::fmt::Debug for Channel<M>
where
    M::Layout: std::fmt::Debug,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Channel")
            .field("topic", &self.topic)
            .field("layout", &self.layout)
            .finish_non_exhaustive()
    }
}

/// Per-channel write state.
#[derive(Debug)]
struct Slot {
    id: u16,
    sequence: u32,
    /// Decimation period (ns); 0 = every write.
    period_ns: u64,
    /// Earliest time of the next message (ns).
    next_due_ns: u64,
}

impl Slot {
    fn due(&self, t_ns: u64) -> bool {
        self.period_ns == 0 || t_ns >= self.next_due_ns
    }

    fn advance(&mut self, t_ns: u64) {
        self.sequence = self.sequence.wrapping_add(1);
        // the next window [k p, (k + 1) p) of simulated time (period 0: every write)
        if let Some(k) = t_ns.checked_div(self.period_ns) {
            self.next_due_ns = k.saturating_add(1).saturating_mul(self.period_ns);
        }
    }
}

/// What a finished recorder wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordStats {
    /// Messages written.
    pub messages: u64,
    /// Chunks written.
    pub chunks: u32,
    /// File size (bytes).
    pub bytes: u64,
    /// Log time of the latest message (ns), if any.
    pub end_time_ns: Option<u64>,
}

/// The run recorder: owns one MCAP file.
///
/// See the [module docs](super) for the call sequence. Not `Sync`: one thread (the simulation
/// loop) writes.
pub struct Recorder {
    id: u64,
    path: PathBuf,
    /// `None` once finished.
    sink: Option<Sink>,
    options: RecorderOptions,
    slots: Vec<Slot>,
    topics: Vec<String>,
    /// Uncompressed bytes in the open chunk.
    unflushed: u64,
    /// Channels were registered since the last flush.
    registered: bool,
    flush_period_ns: u64,
    next_flush_ns: u64,
    messages: u64,
    end_time_ns: Option<u64>,
    /// Optional second consumer of every channel and message (the live WebSocket server).
    mirror: Option<Box<dyn Mirror>>,
}

/// A second consumer of a recorder's channels and messages, e.g. a live Foxglove server
/// ([`super::live::LiveServer`]). Channels are advertised as they are registered; every kept
/// message is handed over with its simulated log time, already JSON-encoded.
pub trait Mirror: Send {
    /// A channel was registered (`slot` is its index in registration order).
    fn advertise(&mut self, slot: usize, topic: &str, schema_name: &str, schema: &[u8]);
    /// A message was written on channel `slot` at simulated time `t_ns`.
    fn message(&mut self, slot: usize, t_ns: u64, data: &[u8]);
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("path", &self.path)
            .field("topics", &self.topics)
            .field("messages", &self.messages)
            .field("finished", &self.sink.is_none())
            .finish_non_exhaustive()
    }
}

impl Recorder {
    /// Creates (or truncates) the MCAP file at `path` and writes its header.
    ///
    /// # Errors
    /// [`LogError::Options`] for invalid options, [`LogError::Io`] if the file cannot be
    /// created, [`LogError::Mcap`] if the header cannot be written.
    pub fn create(path: impl AsRef<Path>, options: RecorderOptions) -> Result<Self, LogError> {
        options.validate()?;
        let path = path.as_ref().to_path_buf();
        let sink = Sink::open(&path, &options)?;
        // flush_period was validated positive and finite; clamp absurd values
        let flush_period_ns = (options.flush_period * 1e9).clamp(1.0, u64::MAX as f64) as u64;
        Ok(Self {
            id: NEXT_RECORDER_ID.fetch_add(1, Ordering::Relaxed),
            path,
            sink: Some(sink),
            options,
            slots: Vec::new(),
            topics: Vec::new(),
            unflushed: 0,
            registered: false,
            flush_period_ns,
            next_flush_ns: flush_period_ns,
            messages: 0,
            end_time_ns: None,
            mirror: None,
        })
    }

    /// Mirrors every channel registered and every message written from now on to `mirror`
    /// (register channels after this call).
    pub fn set_mirror(&mut self, mirror: Box<dyn Mirror>) {
        self.mirror = Some(mirror);
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The options the recorder was created with.
    pub fn options(&self) -> &RecorderOptions {
        &self.options
    }

    /// Registers a channel that takes every write.
    ///
    /// # Errors
    /// [`LogError::Topic`] for an empty or already registered topic, [`LogError::Json`] or
    /// [`LogError::Mcap`] if the schema or channel record cannot be written.
    pub fn channel<M: Message>(
        &mut self,
        topic: &str,
        layout: M::Layout,
    ) -> Result<Channel<M>, LogError> {
        self.register(topic, layout, 0)
    }

    /// Registers a channel that keeps one message per `period` seconds of simulated time (e.g.
    /// `/tf` at 0.01 s while the simulation steps at 1 ms): the first write in each window
    /// `[k period, (k + 1) period)`. Other writes return `Ok(false)` and are dropped.
    ///
    /// # Errors
    /// As [`Recorder::channel`], and [`LogError::Options`] if `period` is negative or not finite.
    pub fn channel_with_period<M: Message>(
        &mut self,
        topic: &str,
        layout: M::Layout,
        period: f64,
    ) -> Result<Channel<M>, LogError> {
        if !(period.is_finite() && period >= 0.0) {
            return Err(LogError::Options(format!(
                "period of `{topic}` must be >= 0 s, got {period}"
            )));
        }
        let period_ns = to_ns(period).map_err(|_| {
            LogError::Options(format!("period of `{topic}` is too large: {period} s"))
        })?;
        self.register(topic, layout, period_ns)
    }

    fn register<M: Message>(
        &mut self,
        topic: &str,
        layout: M::Layout,
        period_ns: u64,
    ) -> Result<Channel<M>, LogError> {
        if topic.is_empty() || self.topics.iter().any(|t| t == topic) {
            return Err(LogError::Topic(topic.to_owned()));
        }
        let sink = self.sink.as_mut().ok_or(LogError::Finished)?;
        let schema = serde_json::to_vec(&M::schema(&layout)).map_err(LogError::Json)?;
        if let Some(m) = self.mirror.as_mut() {
            m.advertise(self.slots.len(), topic, M::schema_name(&layout), &schema);
        }
        let id = sink.register(Registration {
            schema_name: M::schema_name(&layout).to_owned(),
            schema,
            topic: topic.to_owned(),
            metadata: M::channel_metadata(&layout),
        })?;
        self.registered = true;
        self.slots.push(Slot {
            id,
            sequence: 0,
            period_ns,
            next_due_ns: 0,
        });
        self.topics.push(topic.to_owned());
        Ok(Channel {
            recorder: self.id,
            slot: self.slots.len() - 1,
            topic: topic.to_owned(),
            layout,
            kind: PhantomData,
        })
    }

    /// Whether a write to `channel` at time `t` would be kept (always true unless the channel
    /// was registered with a period). Lets the caller skip computing a decimated message.
    ///
    /// # Errors
    /// [`LogError::Time`] for an invalid time, [`LogError::ForeignChannel`] for a handle of
    /// another recorder.
    pub fn due<M: Message>(&self, channel: &Channel<M>, t: f64) -> Result<bool, LogError> {
        let t_ns = to_ns(t)?;
        Ok(self.slot(channel)?.due(t_ns))
    }

    /// Writes one message on `channel` at simulated time `t` (seconds; log and publish time are
    /// `t` in nanoseconds). Returns `Ok(false)` if a decimated channel dropped it.
    ///
    /// # Errors
    /// [`LogError::Length`] if `data` does not match the channel's layout (nothing is written),
    /// [`LogError::Time`] for an invalid time, [`LogError::ForeignChannel`] for a handle of
    /// another recorder, [`LogError::Mcap`] or [`LogError::Writer`] if the file cannot be
    /// written (the writer thread's error shows up at a later call).
    pub fn write<M: Message>(
        &mut self,
        channel: &Channel<M>,
        t: f64,
        data: M::Data<'_>,
    ) -> Result<bool, LogError> {
        let t_ns = to_ns(t)?;
        if !self.slot(channel)?.due(t_ns) {
            return Ok(false);
        }
        // close the open chunk when it is big enough or old enough, but only between time
        // steps, so a chunk (and a killed run's log) never ends halfway through a step
        let new_step = self.end_time_ns.is_none_or(|end| t_ns > end);
        if new_step && (self.unflushed >= self.options.chunk_bytes || t_ns >= self.next_flush_ns) {
            self.close_chunk()?;
            self.next_flush_ns = t_ns.saturating_add(self.flush_period_ns);
        }
        // put newly registered schemas and channels in a chunk of their own, so a killed run
        // keeps them even if it dies before the first regular flush
        if self.registered {
            self.close_chunk()?;
        }

        // encode and hand over
        let sink = self.sink.as_mut().ok_or(LogError::Finished)?;
        let slot = &mut self.slots[channel.slot];
        let header = MessageHeader {
            channel_id: slot.id,
            sequence: slot.sequence,
            log_time: t_ns,
            publish_time: t_ns,
        };
        let mirror = self.mirror.as_mut();
        let slot_index = channel.slot;
        let len = sink
            .write(&header, |out| {
                let start = out.len();
                M::encode(&channel.layout, t_ns, data, out)?;
                if let Some(m) = mirror {
                    m.message(slot_index, t_ns, &out[start..]);
                }
                Ok(())
            })
            .map_err(|e| e.on_topic(&channel.topic))?;
        slot.advance(t_ns);
        self.messages += 1;
        self.end_time_ns = Some(self.end_time_ns.map_or(t_ns, |e| e.max(t_ns)));
        self.unflushed += (len + MESSAGE_OVERHEAD) as u64;
        Ok(true)
    }

    /// Stores a file in the log as an MCAP attachment (e.g. `robot.urdf`, `application/xml`;
    /// the resolved config, `application/toml`). Its log time is the latest message time.
    /// It is written through to the file before this returns, with the writer thread too, so
    /// a file that cannot be written (a full disk) is an error here, the same way every time.
    ///
    /// # Errors
    /// [`LogError::Mcap`], [`LogError::Io`] or [`LogError::Writer`] if it cannot be written.
    pub fn attach(&mut self, name: &str, media_type: &str, data: &[u8]) -> Result<(), LogError> {
        let log_time = self.end_time_ns.unwrap_or(0);
        let sink = self.sink.as_mut().ok_or(LogError::Finished)?;
        sink.attach(AttachmentData {
            name: name.to_owned(),
            media_type: media_type.to_owned(),
            data: data.to_vec(),
            log_time,
        })?;
        sink.sync()?;
        self.chunk_closed();
        Ok(())
    }

    /// Writes an MCAP metadata record (e.g. `ctl_run` with version, seed and config hash).
    ///
    /// # Errors
    /// [`LogError::Mcap`] or [`LogError::Writer`] if it cannot be written.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: &BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        let sink = self.sink.as_mut().ok_or(LogError::Finished)?;
        sink.metadata(Metadata {
            name: name.to_owned(),
            metadata: entries.clone(),
        })?;
        self.chunk_closed();
        Ok(())
    }

    /// Closes the open chunk (if any) and returns once everything written so far is in the OS's
    /// hands (a killed process keeps it).
    ///
    /// # Errors
    /// [`LogError::Mcap`] or [`LogError::Writer`] if it cannot be written.
    pub fn flush(&mut self) -> Result<(), LogError> {
        self.sink.as_mut().ok_or(LogError::Finished)?.flush(true)?;
        self.chunk_closed();
        Ok(())
    }

    /// Returns once the writer thread has taken in everything written so far, without closing
    /// the open chunk (whose messages stay in memory until it closes). Does nothing when
    /// [`RecorderOptions::background`] is off.
    ///
    /// # Errors
    /// [`LogError::Writer`] if the writer thread failed.
    pub fn sync(&mut self) -> Result<(), LogError> {
        self.sink.as_mut().ok_or(LogError::Finished)?.sync()
    }

    /// Closes the open chunk without waiting for the writer thread (the periodic flush).
    fn close_chunk(&mut self) -> Result<(), LogError> {
        self.sink.as_mut().ok_or(LogError::Finished)?.flush(false)?;
        self.chunk_closed();
        Ok(())
    }

    fn chunk_closed(&mut self) {
        self.unflushed = 0;
        self.registered = false;
    }

    /// Messages written so far.
    pub fn message_count(&self) -> u64 {
        self.messages
    }

    /// Writes the last chunk, the summary (schemas, channels, statistics, indexes) and the
    /// footer, and closes the file.
    ///
    /// # Errors
    /// [`LogError::Mcap`], [`LogError::Io`] or [`LogError::Writer`] if the file could not be
    /// written to its end.
    pub fn finish(mut self) -> Result<RecordStats, LogError> {
        let sink = self.sink.take().ok_or(LogError::Finished)?;
        let finished = sink.finish()?;
        Ok(RecordStats {
            messages: self.messages,
            chunks: finished.chunks,
            bytes: finished.bytes,
            end_time_ns: self.end_time_ns,
        })
    }

    fn slot<M: Message>(&self, channel: &Channel<M>) -> Result<&Slot, LogError> {
        if channel.recorder != self.id {
            return Err(LogError::ForeignChannel(channel.topic.clone()));
        }
        self.slots
            .get(channel.slot)
            .ok_or_else(|| LogError::ForeignChannel(channel.topic.clone()))
    }
}

impl Drop for Recorder {
    /// Finishes the file if [`Recorder::finish`] was not called; errors are ignored.
    fn drop(&mut self) {
        if let Some(sink) = self.sink.take() {
            let _ = sink.finish();
        }
    }
}

/// Seconds to nanoseconds, rounded to the nearest.
///
/// # Errors
/// [`LogError::Time`] if `t` is negative, not finite, or beyond `u64` nanoseconds.
pub(crate) fn to_ns(t: f64) -> Result<u64, LogError> {
    let ns = (t * 1e9).round();
    if t.is_finite() && ns >= 0.0 && ns < u64::MAX as f64 {
        Ok(ns as u64)
    } else {
        Err(LogError::Time(t))
    }
}
