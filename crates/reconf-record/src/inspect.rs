//! What a recording holds, and one topic as a table.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::Path;

use serde::Serialize;
use serde_json::Value;

use crate::recover::{Item, scan};
use crate::{RecordError, Result};

/// One channel of [`Info`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ChannelInfo {
    /// Topic.
    pub topic: String,
    /// Schema name.
    pub schema: String,
    /// Schema encoding.
    pub schema_encoding: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages.
    pub messages: u64,
}

/// A recording's contents.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Info {
    /// File size, bytes.
    pub bytes: u64,
    /// Writing library.
    pub library: String,
    /// Profile.
    pub profile: String,
    /// Chunk compression.
    pub compression: String,
    /// Chunks.
    pub chunks: usize,
    /// Messages.
    pub messages: u64,
    /// Earliest and latest log time, s (null without messages).
    pub start_s: Option<f64>,
    /// Latest log time, s.
    pub end_s: Option<f64>,
    /// `end_s - start_s`.
    pub duration_s: f64,
    /// Channels, by topic.
    pub channels: Vec<ChannelInfo>,
    /// Metadata records: name and entries.
    pub metadata: Vec<(String, BTreeMap<String, String>)>,
    /// Attachments: name, media type, bytes.
    pub attachments: Vec<(String, String, usize)>,
    /// Whether the file ends properly (summary and index written).
    pub complete: bool,
    /// For a truncated file: where reading stopped (`reconf-cli mcap recover` repairs it).
    pub stopped: Option<String>,
}

fn read(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| RecordError::Io(format!("reading {}: {e}", path.display())))
}

/// Summarises `path` (also a truncated file: everything up to where it is cut).
pub fn info(path: &Path) -> Result<Info> {
    let buf = read(path)?;
    let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
    let (mut start, mut end) = (u64::MAX, 0u64);
    let mut metadata = Vec::new();
    let mut attachments = Vec::new();
    let report = scan(&buf, |_, item| {
        match item {
            Item::Message(h, _) => {
                *counts.entry(h.channel_id).or_insert(0) += 1;
                start = start.min(h.log_time);
                end = end.max(h.log_time);
            }
            Item::Metadata(m) => metadata.push((m.name.clone(), m.metadata.clone())),
            Item::Attachment(name, media, _, data) => {
                attachments.push((name.to_string(), media.to_string(), data.len()))
            }
        }
        Ok(())
    })?;
    let mut channels: Vec<ChannelInfo> = report
        .channels
        .iter()
        .map(|(id, c)| {
            let s = report.schemas.get(&c.schema_id);
            ChannelInfo {
                topic: c.topic.clone(),
                schema: s.map_or(String::new(), |s| s.name.clone()),
                schema_encoding: s.map_or(String::new(), |s| s.encoding.clone()),
                message_encoding: c.message_encoding.clone(),
                messages: counts.get(id).copied().unwrap_or(0),
            }
        })
        .collect();
    channels.sort_by(|a, b| a.topic.cmp(&b.topic));
    let messages = counts.values().sum();
    let has = messages > 0;
    Ok(Info {
        bytes: buf.len() as u64,
        library: report.library,
        profile: report.profile,
        compression: report.compression,
        chunks: report.chunks,
        messages,
        start_s: has.then_some(start as f64 * 1e-9),
        end_s: has.then_some(end as f64 * 1e-9),
        duration_s: if has { (end - start) as f64 * 1e-9 } else { 0.0 },
        channels,
        metadata,
        attachments,
        complete: report.complete,
        stopped: report.stopped,
    })
}

/// A leaf of a flattened message.
#[derive(Debug, Clone, PartialEq)]
enum Leaf {
    Null,
    Bool(bool),
    Number(String),
    Text(String),
}

/// Flattens one JSON message into `(column, leaf)` pairs in the order the fields are written
/// (objects by `.key`, arrays by `.index`), without building a map that would sort them.
struct Flatten<'a> {
    prefix: String,
    out: &'a mut Vec<(String, Leaf)>,
}

impl<'de> serde::de::DeserializeSeed<'de> for Flatten<'_> {
    type Value = ();
    fn deserialize<D: serde::Deserializer<'de>>(self, d: D) -> std::result::Result<(), D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> serde::de::Visitor<'de> for Flatten<'_> {
    type Value = ();
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a JSON value")
    }
    fn visit_unit<E>(self) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Null));
        Ok(())
    }
    fn visit_none<E>(self) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Null));
        Ok(())
    }
    fn visit_bool<E>(self, v: bool) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Bool(v)));
        Ok(())
    }
    fn visit_i64<E>(self, v: i64) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Number(v.to_string())));
        Ok(())
    }
    fn visit_u64<E>(self, v: u64) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Number(v.to_string())));
        Ok(())
    }
    fn visit_f64<E>(self, v: f64) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Number(Value::from(v).to_string())));
        Ok(())
    }
    fn visit_str<E>(self, v: &str) -> std::result::Result<(), E> {
        self.out.push((self.prefix, Leaf::Text(v.to_string())));
        Ok(())
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> std::result::Result<(), A::Error> {
        let mut i = 0;
        loop {
            let prefix = format!("{}.{i}", self.prefix);
            if seq.next_element_seed(Flatten { prefix, out: &mut *self.out })?.is_none() {
                return Ok(());
            }
            i += 1;
        }
    }
    fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> std::result::Result<(), A::Error> {
        while let Some(k) = map.next_key::<String>()? {
            let prefix = if self.prefix.is_empty() { k } else { format!("{}.{k}", self.prefix) };
            map.next_value_seed(Flatten { prefix, out: &mut *self.out })?;
        }
        Ok(())
    }
}

fn flatten(data: &[u8]) -> std::result::Result<Vec<(String, Leaf)>, serde_json::Error> {
    use serde::de::DeserializeSeed;
    let mut out = Vec::new();
    let mut de = serde_json::Deserializer::from_slice(data);
    Flatten { prefix: String::new(), out: &mut out }.deserialize(&mut de)?;
    de.end()?;
    Ok(out)
}

fn cell(v: Option<&Leaf>) -> String {
    match v {
        None | Some(Leaf::Null) => String::new(),
        Some(Leaf::Bool(b)) => b.to_string(),
        Some(Leaf::Number(n)) => n.clone(),
        Some(Leaf::Text(s)) => {
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.clone()
            }
        }
    }
}

/// Writes the messages of `topic` as CSV: `log_time_s` then one column per field (nested
/// fields dotted, array entries indexed), in the order they first appear. Returns the rows.
pub fn export_csv(path: &Path, topic: &str, out: &mut impl Write) -> Result<usize> {
    let buf = read(path)?;
    let mut rows: Vec<(u64, Vec<(String, Leaf)>)> = Vec::new();
    let mut channel = None;
    let report = scan(&buf, |report, item| {
        if let Item::Message(h, data) = item {
            let c = &report.channels[&h.channel_id];
            if c.topic != topic {
                return Ok(());
            }
            if c.message_encoding != "json" {
                return Err(RecordError::Format(format!(
                    "topic {topic} is {}-encoded; only JSON topics export to CSV",
                    c.message_encoding
                )));
            }
            channel = Some(h.channel_id);
            let flat = flatten(data)
                .map_err(|e| RecordError::Format(format!("{topic}: message {} is not JSON: {e}", h.sequence)))?;
            rows.push((h.log_time, flat));
        }
        Ok(())
    })?;
    if channel.is_none() {
        let topics: Vec<&str> = report.channels.values().map(|c| c.topic.as_str()).collect();
        if !topics.contains(&topic) {
            return Err(RecordError::Invalid(format!(
                "no topic {topic} in {}; topics: {}",
                path.display(),
                topics.join(", ")
            )));
        }
    }
    let mut columns: Vec<String> = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for (_, r) in &rows {
        for (k, _) in r {
            if seen.insert(k.clone()) {
                columns.push(k.clone());
            }
        }
    }
    let io = |e: std::io::Error| RecordError::Io(e.to_string());
    let header: Vec<String> = std::iter::once("log_time_s".to_string()).chain(columns.iter().cloned()).collect();
    writeln!(out, "{}", header.join(",")).map_err(io)?;
    for (t, r) in &rows {
        let map: BTreeMap<&str, &Leaf> = r.iter().map(|(k, v)| (k.as_str(), v)).collect();
        let mut line = format!("{}", *t as f64 * 1e-9);
        for c in &columns {
            line.push(',');
            line.push_str(&cell(map.get(c.as_str()).copied()));
        }
        writeln!(out, "{line}").map_err(io)?;
    }
    Ok(rows.len())
}
