//! The CLI's one mapping from errors to exit codes, and its one way to read an input.
//!
//! Every library error says which class it is ([`Classify`]); [`lib_error`] turns it into an
//! `anyhow::Error` that carries its exit code, and [`finish`] prints the chain and exits with
//! it. Exit codes: 0 success, 1 runtime failure, 2 invalid input, 3 infeasible target, 130
//! stopped by Ctrl-C.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use reconf_bistable::BistableError;
use reconf_hw::HwError;
use reconf_hw::protocol::CommandError;
use reconf_origami::OrigamiError;
use reconf_record::RecordError;
use reconf_robot::RobotError;
use reconf_sim::SimError;

/// Exit codes documented in `--help` and the README.
pub mod exit {
    pub const RUNTIME: u8 = 1;
    pub const INVALID_INPUT: u8 = 2;
    pub const INFEASIBLE: u8 = 3;
    /// Stopped by Ctrl-C (the results so far are printed and recordings finished).
    pub const INTERRUPTED: u8 = 130;
}

/// An error that carries its own exit code (bad input, infeasible target, Ctrl-C).
/// Anything else that reaches [`finish`] exits with [`exit::RUNTIME`].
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

/// What a library error means for the exit code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// The input was wrong (exit 2).
    Invalid,
    /// The target cannot be met; the message says why and what is feasible (exit 3).
    Infeasible,
    /// Anything else: I/O, non-convergence, a lost port (exit 1).
    Runtime,
}

/// A library error that knows its [`Class`].
pub trait Classify: std::error::Error + Send + Sync + 'static {
    fn class(&self) -> Class;
}

/// A library error as the CLI reports it: its message, with its exit code.
pub fn lib_error<E: Classify>(err: E) -> anyhow::Error {
    classified(err, None)
}

/// A library error about an input file: the file's name, then the error, with its exit code.
pub fn file_error<E: Classify>(path: &Path, err: E) -> anyhow::Error {
    classified(err, Some(path))
}

/// The error with its exit code; about a file, its message starts with the file's name.
fn classified<E: Classify>(err: E, path: Option<&Path>) -> anyhow::Error {
    let message = match path {
        Some(path) => format!("{}: {err}", path.display()),
        None => err.to_string(),
    };
    match err.class() {
        Class::Invalid => invalid(message),
        Class::Infeasible => infeasible(message),
        Class::Runtime if path.is_some() => anyhow::Error::new(err).context(message),
        Class::Runtime => anyhow::Error::new(err),
    }
}

impl Classify for BistableError {
    fn class(&self) -> Class {
        match self {
            Self::InvalidParameter { .. } | Self::ModuleFile(_) | Self::OutsideTuningBox(_) => Class::Invalid,
            Self::Infeasible { .. } => Class::Infeasible,
            _ => Class::Runtime,
        }
    }
}

impl Classify for OrigamiError {
    fn class(&self) -> Class {
        match self {
            Self::InvalidInput { .. } | Self::ImpossibleGeometry(_) | Self::WrongLength { .. } | Self::StackFile(_) => {
                Class::Invalid
            }
            Self::BeyondReach { .. } => Class::Infeasible,
            _ => Class::Runtime,
        }
    }
}

impl Classify for SimError {
    fn class(&self) -> Class {
        match self {
            Self::InvalidParameter(_) => Class::Invalid,
            Self::Origami(o) => o.class(),
            _ => Class::Runtime,
        }
    }
}

impl Classify for RobotError {
    fn class(&self) -> Class {
        match self {
            Self::Invalid(_) => Class::Invalid,
            Self::Origami(o) => o.class(),
            Self::Sim(s) => s.class(),
            _ => Class::Runtime,
        }
    }
}

impl Classify for RecordError {
    fn class(&self) -> Class {
        match self {
            Self::Invalid(_) | Self::Format(_) => Class::Invalid,
            _ => Class::Runtime,
        }
    }
}

impl Classify for HwError {
    fn class(&self) -> Class {
        match self {
            Self::Refused {
                error: CommandError::OutOfRange | CommandError::BadChannel | CommandError::BadLease,
                ..
            }
            | Self::InvalidArgument(_) => Class::Invalid,
            _ => Class::Runtime,
        }
    }
}

/// Reads an input file (`-`: stdin) as text; a file that cannot be read is invalid input
/// that names what it was (`what`: "stack file", "script", ...).
pub fn read_input(path: &Path, what: &str) -> Result<String> {
    let read =
        if path.as_os_str() == "-" { std::io::read_to_string(std::io::stdin()) } else { std::fs::read_to_string(path) };
    read.map_err(|e| invalid(format!("reading {what} {}: {e}", path.display())))
}

/// Reads and parses a TOML input; a parse error names the file.
pub fn read_toml<T: serde::de::DeserializeOwned>(path: &Path, what: &str) -> Result<T> {
    let text = read_input(path, what)?;
    toml::from_str(&text).map_err(|e| invalid(format!("{}: {e}", path.display())))
}

/// The exit code an error chain carries (runtime unless a cause says otherwise).
pub fn exit_code(err: &anyhow::Error) -> u8 {
    err.chain()
        .find_map(|cause| cause.downcast_ref::<Coded>().map(|c| c.code))
        .or_else(|| err.chain().find_map(|c| c.downcast_ref::<clap::Error>().map(|_| exit::INVALID_INPUT)))
        .unwrap_or(exit::RUNTIME)
}

/// Maps the command's result to an exit code and prints the error chain on stderr.
pub fn finish(result: Result<()>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err}");
            for cause in err.chain().skip(1) {
                eprintln!("  caused by: {cause}");
            }
            ExitCode::from(exit_code(&err))
        }
    }
}
