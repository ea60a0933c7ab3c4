//! The crash-safe MCAP writer every recording goes through.
//!
//! Messages are JSON (schema encoding `jsonschema`), so any MCAP tool can read them without
//! generated code. The file is chunked and compressed; the current chunk is closed and handed
//! to the operating system at least every [`RecorderOptions::flush_period`] (by the writing
//! thread when it writes, or by a background flusher when it does not), so a process killed at
//! any moment loses at most that much. [`Recorder::finish`] (or dropping the recorder) writes
//! the summary and the index.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use mcap::records::MessageHeader;
use serde::Serialize;

use crate::{RecordError, Result};

/// Chunk compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Compression {
    /// zstd (the default: best ratio at this data rate).
    #[default]
    Zstd,
    /// LZ4 (faster, larger files).
    Lz4,
    /// None.
    None,
}

impl Compression {
    /// Parses `zstd`, `lz4` or `none`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "zstd" => Ok(Self::Zstd),
            "lz4" => Ok(Self::Lz4),
            "none" => Ok(Self::None),
            other => Err(RecordError::Invalid(format!("compression `{other}`: give zstd, lz4 or none"))),
        }
    }

    fn mcap(self) -> Option<mcap::Compression> {
        match self {
            Self::Zstd => Some(mcap::Compression::Zstd),
            Self::Lz4 => Some(mcap::Compression::Lz4),
            Self::None => None,
        }
    }
}

/// How a recording is written.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RecorderOptions {
    /// Chunk compression.
    pub compression: Compression,
    /// The longest a written message waits before it reaches the file (the most a killed
    /// process loses). 0.5 s by default, so that a kill loses well under a second.
    pub flush_period: Duration,
    /// A chunk is also closed when it holds this many uncompressed bytes.
    pub chunk_bytes: u64,
}

impl Default for RecorderOptions {
    fn default() -> Self {
        Self { compression: Compression::Zstd, flush_period: Duration::from_millis(500), chunk_bytes: 1 << 20 }
    }
}

/// A channel of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct ChannelId(u16);

/// A message schema: its name and its JSON Schema text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Schema {
    /// Schema name, e.g. `foxglove.FrameTransform`.
    pub name: &'static str,
    /// JSON Schema document.
    pub json_schema: &'static str,
}

struct Inner {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    sequence: BTreeMap<u16, u32>,
    /// Messages written since the last flush.
    pending: u64,
    last_flush: Instant,
    scratch: Vec<u8>,
    error: Option<String>,
}

impl Inner {
    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>> {
        if let Some(e) = &self.error {
            return Err(RecordError::Io(format!("an earlier write failed: {e}")));
        }
        self.writer.as_mut().ok_or(RecordError::Finished)
    }

    /// Closes the chunk and hands the file over; `force` also when no message is pending
    /// (the header, schemas and metadata written so far).
    fn flush(&mut self, force: bool) -> Result<()> {
        if (self.pending == 0 && !force) || self.writer.is_none() {
            self.last_flush = Instant::now();
            return Ok(());
        }
        let r = self.writer()?.flush();
        self.last_flush = Instant::now();
        self.pending = 0;
        r.map_err(|e| self.fail(e))
    }

    fn fail(&mut self, e: impl std::fmt::Display) -> RecordError {
        let msg = e.to_string();
        self.error = Some(msg.clone());
        RecordError::Io(msg)
    }
}

struct Shared {
    inner: Mutex<Inner>,
    stop: AtomicBool,
    wake: Condvar,
    wake_lock: Mutex<()>,
}

fn lock(shared: &Shared) -> MutexGuard<'_, Inner> {
    // A panic while holding the lock leaves a usable writer (the worst case is a half
    // serialised scratch buffer, which is cleared before each use).
    shared.inner.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// What a finished recording holds.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordingSummary {
    /// The file.
    pub path: PathBuf,
    /// Messages written.
    pub messages: u64,
    /// Channels.
    pub channels: usize,
    /// File size, bytes.
    pub bytes: u64,
}

/// An MCAP recording being written.
pub struct Recorder {
    path: PathBuf,
    shared: Arc<Shared>,
    flusher: Option<JoinHandle<()>>,
    options: RecorderOptions,
    schemas: BTreeMap<&'static str, u16>,
    channels: BTreeMap<String, ChannelId>,
    messages: u64,
}

impl std::fmt::Debug for Recorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder").field("path", &self.path).field("messages", &self.messages).finish()
    }
}

/// Wall-clock time since the Unix epoch, ns (the messages' publish time).
pub fn wall_clock_ns() -> u64 {
    SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64)
}

/// Seconds to MCAP nanoseconds (negative or non-finite times clamp to 0).
pub fn seconds_to_ns(t_s: f64) -> u64 {
    if t_s.is_finite() && t_s > 0.0 { (t_s * 1e9).round() as u64 } else { 0 }
}

impl Recorder {
    /// Creates (or truncates) `path` and writes the MCAP header (profile empty, library
    /// `reconf`).
    pub fn create(path: impl AsRef<Path>, options: RecorderOptions) -> Result<Self> {
        let path = path.as_ref().to_path_buf();
        if options.flush_period.is_zero() {
            return Err(RecordError::Invalid("flush period must be positive".into()));
        }
        let file = File::create(&path).map_err(|e| RecordError::Io(format!("creating {}: {e}", path.display())))?;
        let writer = mcap::WriteOptions::new()
            .compression(options.compression.mcap())
            // zstd level 1 and LZ4's fastest: a recording must not slow the run down; the
            // data (repeated field names, slowly changing numbers) compresses well anyway.
            .compression_level(1)
            .chunk_size(Some(options.chunk_bytes))
            .library(format!("reconf {}", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::with_capacity(1 << 16, file))
            .map_err(|e| RecordError::Io(format!("{}: {e}", path.display())))?;
        let shared = Arc::new(Shared {
            inner: Mutex::new(Inner {
                writer: Some(writer),
                sequence: BTreeMap::new(),
                pending: 0,
                last_flush: Instant::now(),
                scratch: Vec::with_capacity(1 << 14),
                error: None,
            }),
            stop: AtomicBool::new(false),
            wake: Condvar::new(),
            wake_lock: Mutex::new(()),
        });
        let period = options.flush_period;
        let for_thread = Arc::clone(&shared);
        let flusher = std::thread::Builder::new()
            .name("mcap-flush".into())
            .spawn(move || flush_loop(&for_thread, period))
            .map_err(|e| RecordError::Io(format!("starting the flusher: {e}")))?;
        Ok(Self {
            path,
            shared,
            flusher: Some(flusher),
            options,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            messages: 0,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Messages written so far.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// The channel for `topic` with `schema`, added on first use.
    pub fn channel(&mut self, topic: &str, schema: Schema) -> Result<ChannelId> {
        if let Some(id) = self.channels.get(topic) {
            return Ok(*id);
        }
        let mut inner = lock(&self.shared);
        let schema_id = match self.schemas.get(schema.name) {
            Some(id) => *id,
            None => {
                let r = inner.writer()?.add_schema(schema.name, "jsonschema", schema.json_schema.as_bytes());
                let id = r.map_err(|e| inner.fail(e))?;
                self.schemas.insert(schema.name, id);
                id
            }
        };
        let r = inner.writer()?.add_channel(schema_id, topic, "json", &BTreeMap::new());
        let id = ChannelId(r.map_err(|e| inner.fail(e))?);
        drop(inner);
        self.channels.insert(topic.to_string(), id);
        Ok(id)
    }

    /// Writes one message: `log_time_ns` on the run's own clock (simulation or controller),
    /// the publish time from the wall clock.
    pub fn write<T: Serialize + ?Sized>(&mut self, channel: ChannelId, log_time_ns: u64, message: &T) -> Result<()> {
        self.write_at(channel, log_time_ns, wall_clock_ns(), message)
    }

    /// Writes one message with an explicit publish time.
    pub fn write_at<T: Serialize + ?Sized>(
        &mut self,
        channel: ChannelId,
        log_time_ns: u64,
        publish_time_ns: u64,
        message: &T,
    ) -> Result<()> {
        let mut guard = lock(&self.shared);
        let inner = &mut *guard;
        inner.scratch.clear();
        serde_json::to_writer(&mut inner.scratch, message).map_err(|e| RecordError::Invalid(e.to_string()))?;
        let seq = inner.sequence.entry(channel.0).or_insert(0);
        *seq = seq.wrapping_add(1);
        let header = MessageHeader {
            channel_id: channel.0,
            sequence: *seq,
            log_time: log_time_ns,
            publish_time: publish_time_ns,
        };
        let Inner { writer, scratch, error, .. } = inner;
        if let Some(e) = error {
            return Err(RecordError::Io(format!("an earlier write failed: {e}")));
        }
        let w = writer.as_mut().ok_or(RecordError::Finished)?;
        if let Err(e) = w.write_to_known_channel(&header, scratch) {
            return Err(inner.fail(e));
        }
        inner.pending += 1;
        self.messages += 1;
        if inner.last_flush.elapsed() >= self.options.flush_period {
            inner.flush(false)?;
        }
        Ok(())
    }

    /// Writes a metadata record (string keys and values).
    pub fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<()> {
        let mut inner = lock(&self.shared);
        let r = inner.writer()?.write_metadata(&mcap::records::Metadata { name: name.to_string(), metadata: entries });
        r.map_err(|e| inner.fail(e))
    }

    /// Attaches a file (e.g. the stack file the run used).
    pub fn attach(&mut self, name: &str, media_type: &str, log_time_ns: u64, data: &[u8]) -> Result<()> {
        let mut inner = lock(&self.shared);
        let attachment = mcap::Attachment {
            log_time: log_time_ns,
            create_time: wall_clock_ns(),
            name: name.to_string(),
            media_type: media_type.to_string(),
            data: std::borrow::Cow::Borrowed(data),
        };
        let r = inner.writer()?.attach(&attachment);
        r.map_err(|e| inner.fail(e))
    }

    /// Closes the current chunk and hands it to the operating system now.
    pub fn flush(&mut self) -> Result<()> {
        lock(&self.shared).flush(true)
    }

    /// Writes the summary and the index and closes the file.
    pub fn finish(mut self) -> Result<RecordingSummary> {
        self.close()
    }

    fn close(&mut self) -> Result<RecordingSummary> {
        self.shared.stop.store(true, Ordering::SeqCst);
        {
            let _g = self.shared.wake_lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            self.shared.wake.notify_all();
        }
        if let Some(h) = self.flusher.take() {
            let _ = h.join();
        }
        let mut inner = lock(&self.shared);
        let Some(mut writer) = inner.writer.take() else {
            return Err(RecordError::Finished);
        };
        let finished = writer.finish();
        let buffered = writer.into_inner();
        let flushed = buffered.into_inner().map_err(|e| e.into_error()).and_then(|f| f.sync_all());
        finished.map_err(|e| RecordError::Io(format!("{}: {e}", self.path.display())))?;
        flushed.map_err(|e| RecordError::Io(format!("{}: {e}", self.path.display())))?;
        let bytes = std::fs::metadata(&self.path).map(|m| m.len()).unwrap_or(0);
        Ok(RecordingSummary { path: self.path.clone(), messages: self.messages, channels: self.channels.len(), bytes })
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        if lock(&self.shared).writer.is_some() {
            let _ = self.close();
        }
    }
}

fn flush_loop(shared: &Shared, period: Duration) {
    let tick = (period / 4).max(Duration::from_millis(10));
    loop {
        {
            let g = shared.wake_lock.lock().unwrap_or_else(std::sync::PoisonError::into_inner);
            if shared.stop.load(Ordering::SeqCst) {
                return;
            }
            let _ = shared.wake.wait_timeout(g, tick);
        }
        if shared.stop.load(Ordering::SeqCst) {
            return;
        }
        let mut inner = lock(shared);
        // Flush once the oldest unflushed message could be `period` old.
        if inner.pending > 0 && inner.last_flush.elapsed() + tick >= period {
            let _ = inner.flush(false);
        }
    }
}
