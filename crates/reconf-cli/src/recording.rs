//! `mcap info | export | recover`, the `--record` options shared by the commands that
//! record, and Ctrl-C handling that lets a recording finish its file.

use std::path::PathBuf;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Result;
use clap::{Args, Subcommand, ValueEnum};
use reconf_record::{Compression, RecorderOptions, RecordingSummary};
use serde_json::json;

use crate::errors::lib_error;
use crate::output::{Format, print};

/// Chunk compression of a recording.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Default)]
pub enum CompressionArg {
    /// zstd (default).
    #[default]
    Zstd,
    /// LZ4.
    Lz4,
    /// None.
    None,
}

impl CompressionArg {
    pub fn get(self) -> Compression {
        match self {
            Self::Zstd => Compression::Zstd,
            Self::Lz4 => Compression::Lz4,
            Self::None => Compression::None,
        }
    }
}

/// Recording options of `simulate` and `hw record`.
#[derive(Debug, Clone, Args)]
pub struct RecordOpts {
    /// Chunk compression of the recording.
    #[arg(long, value_enum, default_value = "zstd")]
    pub compression: CompressionArg,
}

impl RecordOpts {
    pub fn options(&self) -> RecorderOptions {
        RecorderOptions { compression: self.compression.get(), ..RecorderOptions::default() }
    }
}

static INTERRUPTED: OnceLock<&'static AtomicBool> = OnceLock::new();

/// Catches Ctrl-C (and SIGTERM) from now on: the running command sees [`interrupted`], ends
/// its loop and finishes its file.
pub fn catch_interrupt() {
    INTERRUPTED.get_or_init(|| {
        let flag: &'static AtomicBool = Box::leak(Box::new(AtomicBool::new(false)));
        // Without a handler (another one installed) Ctrl-C keeps its default: the recording
        // is then cut like a kill and `mcap recover` repairs it.
        let _ = ctrlc::set_handler(move || flag.store(true, Ordering::SeqCst));
        flag
    });
}

/// Whether Ctrl-C was pressed since [`catch_interrupt`].
pub fn interrupted() -> bool {
    INTERRUPTED.get().is_some_and(|f| f.load(Ordering::SeqCst))
}

/// `mcap`: inspect, export and repair recordings.
#[derive(Debug, Args)]
pub struct McapArgs {
    #[command(subcommand)]
    command: McapCommand,
}

#[derive(Debug, Subcommand)]
enum McapCommand {
    /// Channels, schemas, message counts, time range (s) and size (bytes) of a recording.
    Info(InfoArgs),
    /// One topic as a table: `log_time_s` then one column per field.
    Export(ExportArgs),
    /// Rewrite a truncated recording (a killed run) into a valid one with every whole message.
    Recover(RecoverArgs),
}

#[derive(Debug, Args)]
struct InfoArgs {
    /// The recording.
    file: PathBuf,
    /// Output format.
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
}

/// Export format.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ExportFormat {
    /// Comma-separated values with a header row.
    Csv,
}

#[derive(Debug, Args)]
struct ExportArgs {
    /// The recording.
    file: PathBuf,
    /// Topic to export, e.g. /end_effector.
    #[arg(long)]
    topic: String,
    /// Output format.
    #[arg(long, value_enum, default_value = "csv")]
    format: ExportFormat,
    /// Write to this file instead of stdout.
    #[arg(long, value_name = "FILE.csv")]
    output: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct RecoverArgs {
    /// The truncated recording.
    input: PathBuf,
    /// The repaired recording to write.
    output: PathBuf,
    /// Chunk compression of the output.
    #[arg(long, value_enum, default_value = "zstd")]
    compression: CompressionArg,
    /// Output format of the report.
    #[arg(long, value_enum, default_value = "table")]
    format: Format,
}

/// `mcap`.
pub fn run(args: McapArgs) -> Result<()> {
    match args.command {
        McapCommand::Info(a) => info(&a),
        McapCommand::Export(a) => export(&a),
        McapCommand::Recover(a) => recover(&a),
    }
}

fn info(a: &InfoArgs) -> Result<()> {
    let i = reconf_record::inspect::info(&a.file).map_err(lib_error)?;
    match a.format {
        Format::Json => print(&format!("{}\n", serde_json::to_string_pretty(&i)?)),
        Format::Csv => {
            let mut out = String::from("topic,schema,message_encoding,messages\n");
            for c in &i.channels {
                out.push_str(&format!("{},{},{},{}\n", c.topic, c.schema, c.message_encoding, c.messages));
            }
            print(&out)
        }
        Format::Table => {
            let mut out = format!(
                "file:        {}\nsize:        {} bytes\nlibrary:     {}\ncompression: {} ({} chunks)\nmessages:    {}\n",
                a.file.display(),
                i.bytes,
                i.library,
                if i.compression.is_empty() { "none" } else { &i.compression },
                i.chunks,
                i.messages
            );
            if let (Some(s), Some(e)) = (i.start_s, i.end_s) {
                out.push_str(&format!("time:        {s:.3} s to {e:.3} s ({:.3} s)\n", i.duration_s));
            }
            out.push_str(&format!(
                "complete:    {}\n",
                if i.complete {
                    "yes (summary and index)".to_string()
                } else {
                    format!("no: {}", i.stopped.as_deref().unwrap_or("no data end"))
                }
            ));
            out.push_str(&format!("\n{:<16} {:<26} {:>9}\n", "topic", "schema", "messages"));
            for c in &i.channels {
                out.push_str(&format!("{:<16} {:<26} {:>9}\n", c.topic, c.schema, c.messages));
            }
            for (name, entries) in &i.metadata {
                out.push_str(&format!("\nmetadata {name}: {} entries", entries.len()));
            }
            for (name, media, bytes) in &i.attachments {
                out.push_str(&format!("\nattachment {name} ({media}, {bytes} bytes)"));
            }
            out.push('\n');
            print(&out)
        }
    }
}

fn export(a: &ExportArgs) -> Result<()> {
    let ExportFormat::Csv = a.format;
    let mut buf = Vec::new();
    reconf_record::inspect::export_csv(&a.file, &a.topic, &mut buf).map_err(lib_error)?;
    match &a.output {
        Some(p) => std::fs::write(p, &buf).map_err(|e| anyhow::anyhow!("writing {}: {e}", p.display())),
        None => print(&String::from_utf8_lossy(&buf)),
    }
}

fn recover(a: &RecoverArgs) -> Result<()> {
    let r = reconf_record::recover::recover(&a.input, &a.output, a.compression.get()).map_err(lib_error)?;
    let doc = json!({
        "input": a.input.display().to_string(),
        "output": a.output.display().to_string(),
        "messages": r.messages,
        "channels": r.channels,
        "metadata": r.metadata,
        "attachments": r.attachments,
        "input_complete": r.input_complete,
        "stopped": r.stopped,
        "input_bytes": r.input_bytes,
        "output_bytes": r.output_bytes,
    });
    match a.format {
        Format::Json => print(&format!("{}\n", serde_json::to_string_pretty(&doc)?)),
        _ => print(&format!(
            "recovered {} messages on {} channels ({} metadata, {} attachments) into {} ({} bytes)\n{}\n",
            r.messages,
            r.channels,
            r.metadata,
            r.attachments,
            a.output.display(),
            r.output_bytes,
            match &r.stopped {
                Some(why) => format!("the input was cut short after its last whole record ({why})"),
                None if r.input_complete => "the input was already complete".to_string(),
                None => "the input ended without a data end".to_string(),
            }
        )),
    }
}

/// Says on stderr what a recording holds.
pub(crate) fn report_recording(summary: &RecordingSummary) {
    eprintln!("recorded {} messages to {} ({} bytes)", summary.messages, summary.path.display(), summary.bytes);
}
