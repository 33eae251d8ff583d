//! Reading a run log back: channels, schemas, message counts and times, attachments, metadata.
//!
//! The reader is lenient: it walks the file from the start with the `mcap` crate's streaming
//! record reader (`mcap::sans_io::LinearReader`, chunks decompressed and CRC-checked), so it
//! needs neither the summary nor the footer. A file whose writer was killed is read up to its
//! last complete record; [`LogReport::finished`] is then false and [`LogReport::stopped`] says
//! why reading ended. It reads the whole file once and keeps message payloads only where asked
//! ([`read_messages`]), or hands each to a callback that keeps what it needs
//! ([`for_each_message`], e.g. a few numbers of every `/osc` message of a long run).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
use serde_json::Value;

use super::LogError;

/// One channel of a log, with its schema and what was read of it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelReport {
    /// MCAP channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Message encoding (`json`).
    pub message_encoding: String,
    /// Schema name (e.g. `foxglove.FrameTransforms`); empty without a schema.
    pub schema_name: String,
    /// Schema encoding (`jsonschema`).
    pub schema_encoding: String,
    /// Schema text.
    pub schema: Vec<u8>,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
    /// Messages read.
    pub message_count: u64,
    /// Log time of the first message read (ns).
    pub first_log_time: Option<u64>,
    /// Log time of the last message read (ns).
    pub last_log_time: Option<u64>,
}

/// One attachment of a log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct AttachmentReport {
    /// File name.
    pub name: String,
    /// Media type.
    pub media_type: String,
    /// Log time (ns).
    pub log_time: u64,
    /// Content.
    pub data: Vec<u8>,
}

/// What [`read_log`] found.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct LogReport {
    /// Channels in id order.
    pub channels: Vec<ChannelReport>,
    /// Attachments in file order.
    pub attachments: Vec<AttachmentReport>,
    /// Metadata records (name, entries) in file order.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Messages read, all channels.
    pub message_count: u64,
    /// Largest message log time read (ns).
    pub last_log_time: Option<u64>,
    /// The file has its summary and footer and was read to its end.
    pub finished: bool,
    /// Why reading stopped before the end, for an unfinished or damaged file.
    pub stopped: Option<String>,
}

impl LogReport {
    /// The channel on `topic`.
    pub fn channel(&self, topic: &str) -> Option<&ChannelReport> {
        self.channels.iter().find(|c| c.topic == topic)
    }
}

/// One decoded message.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedMessage {
    /// Log time (ns).
    pub log_time: u64,
    /// The message, parsed as JSON.
    pub value: Value,
}

/// Reads the log at `path` leniently: a file without summary or footer is read up to its last
/// complete record.
///
/// # Errors
/// [`LogError::Io`] if the file cannot be opened or read. Damage inside the file is not an error:
/// reading stops there and [`LogReport::stopped`] says why.
pub fn read_log(path: impl AsRef<Path>) -> Result<LogReport, LogError> {
    scan(path.as_ref(), |_, _, _| Ok(()))
}

/// Reads and parses every message on `topic` (lenient, as [`read_log`]).
///
/// # Errors
/// [`LogError::Io`] if the file cannot be read, [`LogError::Json`] if a message on `topic` is not
/// valid JSON.
pub fn read_messages(path: impl AsRef<Path>, topic: &str) -> Result<Vec<LoggedMessage>, LogError> {
    let mut messages = Vec::new();
    for_each_message(path, &[topic], |_, log_time, value| {
        messages.push(LoggedMessage { log_time, value });
        Ok(())
    })?;
    Ok(messages)
}

/// Parses every message on one of `topics` and hands it to `f` (topic, log time in ns, value)
/// in file order, keeping none of them (lenient, as [`read_log`]), so a long log's large
/// messages can be reduced to a few numbers each.
///
/// # Errors
/// As [`read_messages`], and whatever `f` returns.
pub fn for_each_message(
    path: impl AsRef<Path>,
    topics: &[&str],
    mut f: impl FnMut(&str, u64, Value) -> Result<(), LogError>,
) -> Result<LogReport, LogError> {
    scan(path.as_ref(), |channel, log_time, data| {
        if topics.contains(&channel.topic.as_str()) {
            let value = serde_json::from_slice(data).map_err(LogError::Json)?;
            f(&channel.topic, log_time, value)?;
        }
        Ok(())
    })
}

/// Walks every record of the file, building the report and calling `on_message` per message.
fn scan(
    path: &Path,
    mut on_message: impl FnMut(&ChannelReport, u64, &[u8]) -> Result<(), LogError>,
) -> Result<LogReport, LogError> {
    let io = |source| LogError::Io {
        path: path.to_path_buf(),
        source,
    };
    let file = File::open(path).map_err(io)?;
    let len = file.metadata().map_err(io)?.len();
    let mut file = BufReader::new(file);

    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_validate_chunk_crcs(true)
            .with_record_length_limit(usize::try_from(len).unwrap_or(usize::MAX)),
    );
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelReport> = BTreeMap::new();
    let mut report = LogReport::default();
    let mut footer = false;

    while let Some(event) = reader.next_event() {
        let event = match event {
            Ok(event) => event,
            Err(e) => {
                report.stopped = Some(e.to_string());
                break;
            }
        };
        let (opcode, data) = match event {
            LinearReadEvent::ReadRequest(n) => {
                let read = file.read(reader.insert(n)).map_err(io)?;
                reader.notify_read(read);
                continue;
            }
            LinearReadEvent::Record { opcode, data } => (opcode, data),
        };
        let record = match mcap::parse_record(opcode, data) {
            Ok(record) => record,
            Err(e) => {
                report.stopped = Some(e.to_string());
                break;
            }
        };
        match record {
            Record::Schema { header, data } => {
                schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
            }
            Record::Channel(c) => {
                // the summary repeats channels: keep the first and its counts
                channels.entry(c.id).or_insert_with(|| {
                    let (name, encoding, schema) =
                        schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    ChannelReport {
                        id: c.id,
                        topic: c.topic,
                        message_encoding: c.message_encoding,
                        schema_name: name,
                        schema_encoding: encoding,
                        schema,
                        metadata: c.metadata,
                        message_count: 0,
                        first_log_time: None,
                        last_log_time: None,
                    }
                });
            }
            Record::Message { header, data } => {
                let Some(channel) = channels.get_mut(&header.channel_id) else {
                    report.stopped =
                        Some(format!("message on unknown channel {}", header.channel_id));
                    break;
                };
                let t = header.log_time;
                channel.message_count += 1;
                channel.first_log_time.get_or_insert(t);
                channel.last_log_time = Some(channel.last_log_time.map_or(t, |l| l.max(t)));
                report.message_count += 1;
                report.last_log_time = Some(report.last_log_time.map_or(t, |l| l.max(t)));
                on_message(channel, t, &data)?;
            }
            Record::Attachment { header, data, .. } => {
                report.attachments.push(AttachmentReport {
                    name: header.name,
                    media_type: header.media_type,
                    log_time: header.log_time,
                    data: data.into_owned(),
                });
            }
            Record::Metadata(m) => report.metadata.push((m.name, m.metadata)),
            Record::Footer(_) => footer = true,
            _ => {}
        }
    }
    report.finished = footer && report.stopped.is_none();
    report.channels = channels.into_values().collect();
    Ok(report)
}
