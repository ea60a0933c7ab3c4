//! Output plumbing shared by every subcommand: formats, exit codes, broken pipes.

use std::io::{self, Write};
use std::process::ExitCode;

use crate::exit;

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

/// An error that carries its own exit code (bad input, infeasible target).
/// Anything else that reaches `finish` exits with [`exit::RUNTIME`].
#[derive(Debug)]
pub struct Coded {
    pub code: u8,
    pub message: String,
}

impl std::fmt::Display for Coded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Coded {}

/// Invalid input: exit code 2.
pub fn invalid(message: impl Into<String>) -> anyhow::Error {
    Coded { code: exit::INVALID_INPUT, message: message.into() }.into()
}

/// Infeasible target: exit code 3.
pub fn infeasible(message: impl Into<String>) -> anyhow::Error {
    Coded { code: exit::INFEASIBLE, message: message.into() }.into()
}

/// Stopped by Ctrl-C: exit code 130.
pub fn interrupted_error() -> anyhow::Error {
    Coded {
        code: exit::INTERRUPTED,
        message: "stopped by Ctrl-C (the output and any recording cover the run so far)".into(),
    }
    .into()
}

/// Writes `text` to stdout; a closed pipe (e.g. `| head`) ends quietly.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        Err(e) if e.kind() == io::ErrorKind::BrokenPipe => std::process::exit(0),
        other => Ok(other?),
    }
}

/// Maps the command's result to an exit code and prints the error chain on stderr.
pub fn finish(result: anyhow::Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            let code = err
                .chain()
                .find_map(|cause| cause.downcast_ref::<Coded>().map(|c| c.code))
                .or_else(|| err.chain().find_map(|c| c.downcast_ref::<clap::Error>().map(|_| exit::INVALID_INPUT)))
                .unwrap_or(exit::RUNTIME);
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(code)
        }
    }
}
