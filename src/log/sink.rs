//! Where encoded messages go: the `mcap` writer, called inline or from a writer thread.
//!
//! [`Backend`] owns the `mcap::Writer` and the file. [`Sink`] runs it either on the caller's
//! thread, or on a writer thread fed with batches of encoded messages, so that compression and
//! file I/O leave the simulation loop. Both execute the same sequence of `mcap` calls (the
//! recorder decides chunk boundaries before anything is sent), so both write the same bytes.
//!
//! Batch framing, per message: channel id (u16), sequence (u32), log time (u64), payload length
//! (u32), all little-endian, then the payload.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{self, Receiver, Sender, SyncSender};
use std::sync::{Arc, Mutex, PoisonError};
use std::thread::JoinHandle;

use mcap::records::{MessageHeader, Metadata};
use mcap::write::NoSeek;

use super::recorder::{Compression, RecorderOptions};
use super::LogError;

type McapWriter = mcap::Writer<NoSeek<BufWriter<File>>>;

/// Bytes of a frame header in a batch.
const FRAME: usize = 2 + 4 + 8 + 4;
/// A batch is sent to the writer thread once it holds this many bytes.
const BATCH_BYTES: usize = 1 << 16;
/// Batches (and other commands) in flight before the caller waits for the writer thread.
const QUEUE: usize = 8;

/// A channel to add: its schema and topic.
#[derive(Debug, Clone)]
pub(super) struct Registration {
    pub schema_name: String,
    pub schema: Vec<u8>,
    pub topic: String,
    pub metadata: BTreeMap<String, String>,
}

/// An attachment to write.
#[derive(Debug, Clone)]
pub(super) struct AttachmentData {
    pub name: String,
    pub media_type: String,
    pub data: Vec<u8>,
    pub log_time: u64,
}

/// What finishing the file produced.
#[derive(Debug, Clone, Copy)]
pub(super) struct Finished {
    pub chunks: u32,
    pub bytes: u64,
}

/// An error of the `mcap` writer on the file at `path`: an I/O error (a full disk, a removed
/// folder) names the file and keeps the system's reason, which `McapError`'s text drops.
fn in_file(path: &Path) -> impl Fn(mcap::McapError) -> LogError + '_ {
    move |e| match e {
        mcap::McapError::Io(source) => LogError::Io {
            path: path.to_path_buf(),
            source,
        },
        e => LogError::Mcap(e),
    }
}

/// The `mcap` writer and its file.
pub(super) struct Backend {
    writer: McapWriter,
    path: PathBuf,
}

impl Backend {
    /// Creates the file and writes the MCAP header.
    pub(super) fn open(path: &Path, options: &RecorderOptions) -> Result<Self, LogError> {
        let file = File::create(path).map_err(|source| LogError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        let compression = match options.compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        };
        // We close chunks ourselves (chunk_size None). disable_seeking builds each chunk in
        // memory and writes it whole; NoSeek counts positions so the BufWriter is never flushed
        // by a seek. No zstd worker threads: the machine's cores belong to the simulation.
        let writer = mcap::WriteOptions::new()
            .compression(compression)
            .compression_level(options.compression_level)
            .compression_threads(0)
            .chunk_size(None)
            .disable_seeking(true)
            .library(format!(
                "ctl/{} {}",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ))
            .create(NoSeek::new(BufWriter::with_capacity(1 << 16, file)))
            .map_err(in_file(path))?;
        Ok(Self {
            writer,
            path: path.to_path_buf(),
        })
    }

    fn register(&mut self, r: &Registration) -> Result<u16, LogError> {
        let schema_id = self
            .writer
            .add_schema(&r.schema_name, "jsonschema", &r.schema)
            .map_err(in_file(&self.path))?;
        self.writer
            .add_channel(schema_id, &r.topic, "json", &r.metadata)
            .map_err(in_file(&self.path))
    }

    fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), LogError> {
        self.writer
            .write_to_known_channel(header, data)
            .map_err(in_file(&self.path))
    }

    /// Writes every message of a batch.
    fn batch(&mut self, mut batch: &[u8]) -> Result<(), LogError> {
        while batch.len() >= FRAME {
            let (frame, rest) = batch.split_at(FRAME);
            let le = |range: std::ops::Range<usize>| {
                let mut b = [0u8; 8];
                b[..range.len()].copy_from_slice(&frame[range]);
                u64::from_le_bytes(b)
            };
            let header = MessageHeader {
                channel_id: le(0..2) as u16,
                sequence: le(2..6) as u32,
                log_time: le(6..14),
                publish_time: le(6..14),
            };
            let len = usize::try_from(le(14..18)).unwrap_or(usize::MAX);
            if rest.len() < len {
                break;
            }
            let (data, rest) = rest.split_at(len);
            self.message(&header, data)?;
            batch = rest;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<(), LogError> {
        self.writer.flush().map_err(in_file(&self.path))
    }

    fn attach(&mut self, a: &AttachmentData) -> Result<(), LogError> {
        self.writer
            .attach(&mcap::Attachment {
                log_time: a.log_time,
                create_time: 0,
                name: a.name.clone(),
                media_type: a.media_type.clone(),
                data: Cow::Borrowed(&a.data),
            })
            .map_err(in_file(&self.path))?;
        self.flush()
    }

    fn metadata(&mut self, m: &Metadata) -> Result<(), LogError> {
        self.writer.write_metadata(m).map_err(in_file(&self.path))?;
        self.flush()
    }

    /// Writes the summary and footer and flushes the file.
    fn finish(mut self) -> Result<Finished, LogError> {
        let summary = self.writer.finish().map_err(in_file(&self.path))?;
        let chunks = summary.stats.map_or(0, |s| s.chunk_count);
        let mut counted = self.writer.into_inner();
        let io = |source| LogError::Io {
            path: self.path.clone(),
            source,
        };
        let bytes = counted.stream_position().map_err(io)?;
        counted.into_inner().flush().map_err(io)?;
        Ok(Finished { chunks, bytes })
    }
}

/// A command for the writer thread.
enum Command {
    Batch(Vec<u8>),
    Register(Registration, SyncSender<Result<u16, String>>),
    Attach(AttachmentData),
    Metadata(Metadata),
    /// Close the open chunk; reply when done if asked to.
    Flush(Option<SyncSender<Result<(), String>>>),
    /// Reply once everything sent before has been handled.
    Sync(SyncSender<Result<(), String>>),
}

/// The writer thread and the caller's side of its queue.
pub(super) struct Worker {
    tx: Option<SyncSender<Command>>,
    recycled: Receiver<Vec<u8>>,
    thread: Option<JoinHandle<Result<Finished, String>>>,
    failed: Arc<Mutex<Option<String>>>,
    batch: Vec<u8>,
}

/// Where messages go.
pub(super) enum Sink {
    /// The caller's thread compresses and writes; `scratch` is the reused encoding buffer.
    Inline {
        backend: Box<Backend>,
        scratch: Vec<u8>,
    },
    /// A writer thread does.
    Thread(Worker),
}

impl Sink {
    /// Opens the file, inline or on a new writer thread.
    pub(super) fn open(path: &Path, options: &RecorderOptions) -> Result<Self, LogError> {
        if !options.background {
            return Ok(Self::Inline {
                backend: Box::new(Backend::open(path, options)?),
                scratch: Vec::with_capacity(1 << 14),
            });
        }
        let (tx, rx) = mpsc::sync_channel(QUEUE);
        let (recycle, recycled) = mpsc::channel();
        let (opened_tx, opened_rx) = mpsc::sync_channel(1);
        let failed = Arc::new(Mutex::new(None));
        let thread_failed = Arc::clone(&failed);
        let (thread_path, thread_options) = (path.to_path_buf(), options.clone());
        let thread = std::thread::Builder::new()
            .name("ctl-log-writer".into())
            .spawn(move || {
                // the writer is made on its own thread, so it need not be Send
                match Backend::open(&thread_path, &thread_options) {
                    Ok(backend) => {
                        let _ = opened_tx.send(Ok(()));
                        serve(backend, &rx, &recycle, &thread_failed)
                    }
                    Err(e) => {
                        let text = e.to_string();
                        let _ = opened_tx.send(Err(e));
                        Err(text)
                    }
                }
            })
            .map_err(|source| LogError::Io {
                path: path.to_path_buf(),
                source,
            })?;
        match opened_rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(e),
            Err(_) => return Err(LogError::Writer("the writer thread did not start".into())),
        }
        Ok(Self::Thread(Worker {
            tx: Some(tx),
            recycled,
            thread: Some(thread),
            failed,
            batch: Vec::with_capacity(BATCH_BYTES + (1 << 14)),
        }))
    }

    /// Adds a schema and a channel; returns the channel id.
    pub(super) fn register(&mut self, r: Registration) -> Result<u16, LogError> {
        match self {
            Self::Inline { backend, .. } => backend.register(&r),
            Self::Thread(w) => {
                let (reply, answer) = mpsc::sync_channel(1);
                w.send_batch()?;
                w.send(Command::Register(r, reply))?;
                w.wait(&answer)
            }
        }
    }

    /// Encodes one message with `encode` and writes it. On an encoding error nothing is written.
    /// Returns the payload length.
    pub(super) fn write(
        &mut self,
        header: &MessageHeader,
        encode: impl FnOnce(&mut Vec<u8>) -> Result<(), LogError>,
    ) -> Result<usize, LogError> {
        match self {
            Self::Inline { backend, scratch } => {
                scratch.clear();
                encode(scratch)?;
                backend.message(header, scratch)?;
                Ok(scratch.len())
            }
            Self::Thread(w) => {
                let start = w.batch.len();
                w.batch.extend_from_slice(&[0; FRAME]);
                if let Err(e) = encode(&mut w.batch) {
                    w.batch.truncate(start);
                    return Err(e);
                }
                let len = w.batch.len() - start - FRAME;
                let Ok(len32) = u32::try_from(len) else {
                    w.batch.truncate(start);
                    return Err(LogError::Writer(format!(
                        "message of {len} bytes is too big"
                    )));
                };
                let frame = &mut w.batch[start..start + FRAME];
                frame[0..2].copy_from_slice(&header.channel_id.to_le_bytes());
                frame[2..6].copy_from_slice(&header.sequence.to_le_bytes());
                frame[6..14].copy_from_slice(&header.log_time.to_le_bytes());
                frame[14..18].copy_from_slice(&len32.to_le_bytes());
                if w.batch.len() >= BATCH_BYTES {
                    w.send_batch()?;
                }
                Ok(len)
            }
        }
    }

    /// Closes the open chunk. With `wait`, returns once the chunk is in the OS's hands.
    pub(super) fn flush(&mut self, wait: bool) -> Result<(), LogError> {
        match self {
            Self::Inline { backend, .. } => backend.flush(),
            Self::Thread(w) => {
                w.send_batch()?;
                if wait {
                    let (reply, answer) = mpsc::sync_channel(1);
                    w.send(Command::Flush(Some(reply)))?;
                    w.wait(&answer)
                } else {
                    w.send(Command::Flush(None))
                }
            }
        }
    }

    /// Returns once everything written so far has reached the `mcap` writer.
    pub(super) fn sync(&mut self) -> Result<(), LogError> {
        match self {
            Self::Inline { .. } => Ok(()),
            Self::Thread(w) => {
                let (reply, answer) = mpsc::sync_channel(1);
                w.send_batch()?;
                w.send(Command::Sync(reply))?;
                w.wait(&answer)
            }
        }
    }

    /// Writes an attachment (closing the open chunk).
    pub(super) fn attach(&mut self, a: AttachmentData) -> Result<(), LogError> {
        match self {
            Self::Inline { backend, .. } => backend.attach(&a),
            Self::Thread(w) => {
                w.send_batch()?;
                w.send(Command::Attach(a))
            }
        }
    }

    /// Writes a metadata record (closing the open chunk).
    pub(super) fn metadata(&mut self, m: Metadata) -> Result<(), LogError> {
        match self {
            Self::Inline { backend, .. } => backend.metadata(&m),
            Self::Thread(w) => {
                w.send_batch()?;
                w.send(Command::Metadata(m))
            }
        }
    }

    /// Writes everything still queued, the summary and the footer; stops the writer thread.
    pub(super) fn finish(self) -> Result<Finished, LogError> {
        match self {
            Self::Inline { backend, .. } => backend.finish(),
            Self::Thread(mut w) => {
                let sent = w.send_batch();
                // closing the queue tells the thread to finish the file
                w.tx = None;
                let joined = match w.thread.take().map(JoinHandle::join) {
                    Some(Ok(result)) => result.map_err(LogError::Writer),
                    Some(Err(_)) => Err(LogError::Writer("the writer thread panicked".into())),
                    None => Err(LogError::Finished),
                };
                sent.and(joined)
            }
        }
    }
}

impl Worker {
    fn send(&mut self, command: Command) -> Result<(), LogError> {
        if let Some(e) = self
            .failed
            .lock()
            .unwrap_or_else(PoisonError::into_inner)
            .as_ref()
        {
            return Err(LogError::Writer(e.clone()));
        }
        let tx = self.tx.as_ref().ok_or(LogError::Finished)?;
        tx.send(command)
            .map_err(|_| LogError::Writer("the writer thread stopped".into()))
    }

    /// Sends the current batch, if any, and starts a new one from a recycled buffer.
    fn send_batch(&mut self) -> Result<(), LogError> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let next = self
            .recycled
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(BATCH_BYTES + (1 << 14)));
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Command::Batch(full))
    }

    fn wait<T>(&self, answer: &Receiver<Result<T, String>>) -> Result<T, LogError> {
        match answer.recv() {
            Ok(result) => result.map_err(LogError::Writer),
            Err(_) => Err(LogError::Writer("the writer thread stopped".into())),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        // Sink::finish joins; this only runs for a worker that was never finished
        self.tx = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
        }
    }
}

/// The writer thread: handles commands until the queue closes, then finishes the file. After
/// the first error it stops writing, answers every request with that error, and reports it.
fn serve(
    mut backend: Backend,
    rx: &Receiver<Command>,
    recycle: &Sender<Vec<u8>>,
    failed: &Mutex<Option<String>>,
) -> Result<Finished, String> {
    let mut error: Option<String> = None;
    for command in rx {
        let ok = error.is_none();
        let result = match command {
            Command::Batch(mut batch) => {
                let result = if ok { backend.batch(&batch) } else { Ok(()) };
                batch.clear();
                let _ = recycle.send(batch);
                result
            }
            Command::Register(r, reply) => {
                let answer = match &error {
                    None => backend.register(&r).map_err(|e| e.to_string()),
                    Some(e) => Err(e.clone()),
                };
                let failure = answer.as_ref().err().cloned();
                let _ = reply.send(answer);
                failure.map_or(Ok(()), |e| Err(LogError::Writer(e)))
            }
            Command::Attach(a) if ok => backend.attach(&a),
            Command::Metadata(m) if ok => backend.metadata(&m),
            Command::Flush(reply) => {
                let result = if ok { backend.flush() } else { Ok(()) };
                if let Some(reply) = reply {
                    let answer = match (&result, &error) {
                        (_, Some(e)) => Err(e.clone()),
                        (Err(e), None) => Err(e.to_string()),
                        (Ok(()), None) => Ok(()),
                    };
                    let _ = reply.send(answer);
                }
                result
            }
            Command::Sync(reply) => {
                let _ = reply.send(error.clone().map_or(Ok(()), Err));
                Ok(())
            }
            Command::Attach(_) | Command::Metadata(_) => Ok(()),
        };
        if let (Err(e), None) = (result, &error) {
            let text = e.to_string();
            *failed.lock().unwrap_or_else(PoisonError::into_inner) = Some(text.clone());
            error = Some(text);
        }
    }
    let finished = backend.finish().map_err(|e| e.to_string());
    match error {
        Some(e) => Err(e),
        None => finished,
    }
}
