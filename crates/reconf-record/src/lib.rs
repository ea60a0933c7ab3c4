//! Recordings of reconf runs as MCAP files that open as a 3D scene in Foxglove (or any MCAP
//! tool): the physics simulation, environment episodes and the controller's telemetry.
//!
//! - [`writer`]: the crash-safe writer (chunked, compressed, flushed at least every half
//!   second, summary and index on finish);
//! - [`foxglove`]: the Foxglove messages, against the published JSON schemas;
//! - [`scene`]: a stack as frames and scene entities;
//! - [`run`]: a simulation or environment run; [`telemetry`]: a hardware run;
//! - [`recover`]: a truncated file rewritten with every whole message;
//! - [`inspect`]: summaries and CSV export.

pub mod foxglove;
pub mod inspect;
pub mod recover;
pub mod robot;
pub mod run;
pub mod scene;
pub mod schemas;
pub mod telemetry;
pub mod writer;

pub use robot::RobotRecorder;
pub use run::{EnvStepRecord, RunInfo, RunRecorder};
pub use scene::{StackScene, StaticScene};
pub use telemetry::TelemetryRecorder;
pub use writer::{Compression, Recorder, RecorderOptions, RecordingSummary};

/// What can go wrong while recording or reading a recording.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RecordError {
    /// A setting or argument that cannot be used.
    #[error("{0}")]
    Invalid(String),
    /// Reading or writing the file failed.
    #[error("{0}")]
    Io(String),
    /// The file is not an MCAP file, or not one reconf can read.
    #[error("{0}")]
    Format(String),
    /// The recording was already finished.
    #[error("the recording is already finished")]
    Finished,
}

/// Result with [`RecordError`].
pub type Result<T> = std::result::Result<T, RecordError>;
