//! Output plumbing shared by every subcommand: formats, rounding and broken pipes.

use std::io::{self, Write};

/// How results are printed on stdout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Format {
    /// Human-readable aligned table (the default).
    #[default]
    Table,
    /// One JSON document (or one per line for streaming commands).
    Json,
    /// Comma-separated values with a header row.
    Csv,
}

/// Writes `text` to stdout; a closed pipe (e.g. `| head`) ends quietly.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => std::process::exit(0),
        other => Ok(other?),
    }
}

/// `v` rounded to `digits` decimals (for JSON output).
pub fn round(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

/// `v` rounded to six decimals.
pub fn r6(v: f64) -> f64 {
    round(v, 6)
}
