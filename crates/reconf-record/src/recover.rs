//! Reading a recording record by record, whole or cut short, and rewriting a truncated one
//! into a valid file.
//!
//! A recording killed mid-run ends inside a chunk: everything up to the last whole record is
//! intact (chunks are closed at every flush), the rest is a partial record. [`scan`] walks the
//! records until the data ends or stops making sense; [`recover`] writes every whole message,
//! schema, channel, metadata record and attachment it found into a new, indexed file.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

use mcap::read::{ChunkReader, LinearReader, Options};
use mcap::records::{MessageHeader, Record};

use crate::writer::Compression;
use crate::{RecordError, Result};

/// A schema as found in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoundSchema {
    /// Name.
    pub name: String,
    /// Encoding (`jsonschema` for reconf's).
    pub encoding: String,
    /// The schema text.
    pub data: Vec<u8>,
}

/// A channel as found in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FoundChannel {
    /// Topic.
    pub topic: String,
    /// Schema id (0: none).
    pub schema_id: u16,
    /// Message encoding.
    pub message_encoding: String,
    /// Channel metadata.
    pub metadata: BTreeMap<String, String>,
}

/// What [`scan`] reports besides the messages.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ScanReport {
    /// Schemas by id.
    pub schemas: BTreeMap<u16, FoundSchema>,
    /// Channels by id.
    pub channels: BTreeMap<u16, FoundChannel>,
    /// Chunks read, and the compression of the first.
    pub chunks: usize,
    /// Compression of the chunks (`zstd`, `lz4` or empty).
    pub compression: String,
    /// The file's profile and writing library (from its header).
    pub profile: String,
    /// The writing library.
    pub library: String,
    /// Whether the data section ended properly (a data-end record and a summary follow).
    pub complete: bool,
    /// Why reading stopped early, for a truncated or damaged file.
    pub stopped: Option<String>,
}

/// One item found by [`scan`], in file order.
#[derive(Debug)]
pub enum Item<'a> {
    /// A message on a known channel.
    Message(&'a MessageHeader, &'a [u8]),
    /// A metadata record.
    Metadata(&'a mcap::records::Metadata),
    /// An attachment: name, media type, log time, data.
    Attachment(&'a str, &'a str, u64, &'a [u8]),
}

fn check_magic(buf: &[u8]) -> Result<()> {
    if buf.len() < mcap::MAGIC.len() || buf[..mcap::MAGIC.len()] != *mcap::MAGIC {
        return Err(RecordError::Format(format!("not an MCAP file ({} bytes, no MCAP magic at the start)", buf.len())));
    }
    Ok(())
}

/// Walks every record of `buf`, calling `visit` for each message, metadata record and
/// attachment; stops at the data end or at the first record that is cut short or damaged
/// (reported in [`ScanReport::stopped`]).
pub fn scan(buf: &[u8], mut visit: impl FnMut(&ScanReport, Item<'_>) -> Result<()>) -> Result<ScanReport> {
    check_magic(buf)?;
    let mut report = ScanReport::default();
    let reader = LinearReader::new_with_options(buf, Options::IgnoreEndMagic.into())
        .map_err(|e| RecordError::Format(e.to_string()))?;
    for record in reader {
        let record = match record {
            Ok(r) => r,
            Err(e) => {
                report.stopped = Some(format!("the file is cut short or damaged inside a record ({e})"));
                break;
            }
        };
        match record {
            Record::Header(h) => {
                report.profile = h.profile;
                report.library = h.library;
            }
            Record::Chunk { header, data } => {
                if report.chunks == 0 {
                    report.compression = header.compression.clone();
                }
                report.chunks += 1;
                let inner = match ChunkReader::new(header, &data) {
                    Ok(r) => r,
                    Err(e) => {
                        report.stopped = Some(format!("chunk {}: {e}", report.chunks));
                        break;
                    }
                };
                let mut failed = None;
                for r in inner {
                    match r {
                        Ok(r) => one(&mut report, r, &mut visit)?,
                        Err(e) => {
                            failed = Some(format!("chunk {}: {e}", report.chunks));
                            break;
                        }
                    }
                }
                if failed.is_some() {
                    report.stopped = failed;
                    break;
                }
            }
            Record::DataEnd(_) => {
                report.complete = true;
                break;
            }
            r => one(&mut report, r, &mut visit)?,
        }
    }
    Ok(report)
}

fn one(
    report: &mut ScanReport,
    record: Record<'_>,
    visit: &mut impl FnMut(&ScanReport, Item<'_>) -> Result<()>,
) -> Result<()> {
    match record {
        Record::Schema { header, data } => {
            report.schemas.insert(
                header.id,
                FoundSchema { name: header.name, encoding: header.encoding, data: data.into_owned() },
            );
        }
        Record::Channel(c) => {
            report.channels.insert(
                c.id,
                FoundChannel {
                    topic: c.topic,
                    schema_id: c.schema_id,
                    message_encoding: c.message_encoding,
                    metadata: c.metadata,
                },
            );
        }
        Record::Message { header, data } if report.channels.contains_key(&header.channel_id) => {
            visit(report, Item::Message(&header, &data))?;
        }
        Record::Metadata(m) => visit(report, Item::Metadata(&m))?,
        Record::Attachment { header, data, .. } => {
            visit(report, Item::Attachment(&header.name, &header.media_type, header.log_time, &data))?;
        }
        _ => {}
    }
    Ok(())
}

/// What [`recover`] kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecoverReport {
    /// Messages kept.
    pub messages: u64,
    /// Channels with at least one message, plus empty ones that were declared.
    pub channels: usize,
    /// Metadata records kept.
    pub metadata: usize,
    /// Attachments kept.
    pub attachments: usize,
    /// Whether the input was already complete.
    pub input_complete: bool,
    /// Why reading the input stopped, if it was cut short.
    pub stopped: Option<String>,
    /// Size of the input and the output, bytes.
    pub input_bytes: u64,
    /// Size of the output, bytes.
    pub output_bytes: u64,
}

/// Rewrites `input` (truncated or whole) into a valid, indexed `output` with every whole
/// message, schema, channel, metadata record and attachment of the input.
pub fn recover(input: &Path, output: &Path, compression: Compression) -> Result<RecoverReport> {
    if input == output {
        return Err(RecordError::Invalid("recover writes a new file: give an output path other than the input".into()));
    }
    let buf = std::fs::read(input).map_err(|e| RecordError::Io(format!("reading {}: {e}", input.display())))?;
    check_magic(&buf)?;
    let file = File::create(output).map_err(|e| RecordError::Io(format!("creating {}: {e}", output.display())))?;
    let io = |e: mcap::McapError| RecordError::Io(format!("{}: {e}", output.display()));
    let mut writer = mcap::WriteOptions::new()
        .compression(match compression {
            Compression::Zstd => Some(mcap::Compression::Zstd),
            Compression::Lz4 => Some(mcap::Compression::Lz4),
            Compression::None => None,
        })
        .library(format!("reconf {} (recovered)", env!("CARGO_PKG_VERSION")))
        .create(BufWriter::new(file))
        .map_err(io)?;
    let mut schema_map: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channel_map: BTreeMap<u16, u16> = BTreeMap::new();
    let (mut messages, mut metadata, mut attachments) = (0u64, 0usize, 0usize);
    let report = scan(&buf, |report, item| {
        match item {
            Item::Message(h, data) => {
                let id = match channel_map.get(&h.channel_id) {
                    Some(id) => *id,
                    None => {
                        let c = &report.channels[&h.channel_id];
                        let schema_id = match (c.schema_id, schema_map.get(&c.schema_id)) {
                            (0, _) => 0,
                            (_, Some(s)) => *s,
                            (old, None) => {
                                let Some(s) = report.schemas.get(&old) else {
                                    return Err(RecordError::Format(format!(
                                        "channel {} names schema {old}, which the file never defines",
                                        c.topic
                                    )));
                                };
                                let new = writer.add_schema(&s.name, &s.encoding, &s.data).map_err(io)?;
                                schema_map.insert(old, new);
                                new
                            }
                        };
                        let new =
                            writer.add_channel(schema_id, &c.topic, &c.message_encoding, &c.metadata).map_err(io)?;
                        channel_map.insert(h.channel_id, new);
                        new
                    }
                };
                let header = MessageHeader { channel_id: id, ..*h };
                writer.write_to_known_channel(&header, data).map_err(io)?;
                messages += 1;
            }
            Item::Metadata(m) => {
                writer.write_metadata(m).map_err(io)?;
                metadata += 1;
            }
            Item::Attachment(name, media_type, log_time, data) => {
                let a = mcap::Attachment {
                    log_time,
                    create_time: log_time,
                    name: name.to_string(),
                    media_type: media_type.to_string(),
                    data: Cow::Borrowed(data),
                };
                writer.attach(&a).map_err(io)?;
                attachments += 1;
            }
        }
        Ok(())
    })?;
    writer.finish().map_err(io)?;
    let inner = writer.into_inner();
    inner
        .into_inner()
        .map_err(|e| e.into_error())
        .and_then(|f| f.sync_all())
        .map_err(|e| RecordError::Io(format!("{}: {e}", output.display())))?;
    Ok(RecoverReport {
        messages,
        channels: channel_map.len(),
        metadata,
        attachments,
        input_complete: report.complete,
        stopped: report.stopped,
        input_bytes: buf.len() as u64,
        output_bytes: std::fs::metadata(output).map(|m| m.len()).unwrap_or(0),
    })
}
