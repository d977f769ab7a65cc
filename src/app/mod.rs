//! Applications over the library: the paper's comparison ([`compare`]), the optimiser runs and
//! their JSON reports ([`optimum_report`]), one Markdown/CSV table writer ([`table`]) and the
//! reference-format trajectory CSV ([`trajectory`]), the integrators' work–precision study
//! ([`integrators`]), the energy over a whole stop ([`stop`]), the shaper × blending search
//! under the stop's energy budget with robustness corners ([`robust_problem`],
//! [`robust_report`]) and the accurate integrator's tolerance study ([`tolerance`]).
//!
//! This layer sits above the physics, the solver, the optimiser and the FMI adapter: it may read
//! [`crate::fmi2::vars`] (to name the FMU parameters of an optimum) but has no FMI ABI and no
//! command-line parser (the `pgep` binary parses its arguments and maps them to the plain option
//! structs here). File I/O and errors are typed ([`AppError`]).

pub mod compare;
pub mod integrators;
pub mod optimum_report;
pub mod robust_problem;
pub mod robust_report;
pub mod stop;
pub mod table;
pub mod tolerance;
pub mod trajectory;

use crate::params::ParamError;
use crate::sim::SimError;
use std::path::{Path, PathBuf};

/// Error of an application run (comparison, optimiser report, CLI command).
#[derive(Debug, thiserror::Error)]
pub enum AppError {
    /// A file could not be read, created or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The I/O error.
        source: std::io::Error,
    },
    /// A JSON file could not be parsed.
    #[error("{}: {source}", path.display())]
    JsonFile {
        /// The file.
        path: PathBuf,
        /// The parse error.
        source: serde_json::Error,
    },
    /// A parameter file could not be applied.
    #[error("{}: {source}", path.display())]
    ParamFile {
        /// The file.
        path: PathBuf,
        /// What was wrong with it.
        source: ParamError,
    },
    /// JSON serialisation or conversion in memory failed.
    #[error(transparent)]
    Json(#[from] serde_json::Error),
    /// An invalid parameter (value, key or type).
    #[error(transparent)]
    Param(#[from] ParamError),
    /// A simulation failed.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A named run of a study failed.
    #[error("{name}: {source}")]
    Run {
        /// The run's profile name.
        name: String,
        /// Why it failed.
        source: SimError,
    },
    /// An override of an optimiser report is not a valid parameter value.
    #[error("{key}: {source}")]
    Override {
        /// The parameter key.
        key: String,
        /// The conversion error.
        source: serde_json::Error,
    },
    /// An FMI call on an instance failed (the FMU packer's reference run).
    #[error("{call} returned {status}")]
    Fmi {
        /// The FMI function.
        call: String,
        /// The status it returned.
        status: String,
    },
    /// A malformed command-line argument or option value (the message names it).
    #[error("{0}")]
    Usage(String),
}

impl AppError {
    /// `map_err` helper: an I/O error on `path`.
    pub fn io(path: &Path) -> impl FnOnce(std::io::Error) -> AppError + '_ {
        move |source| AppError::Io {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Writes `text` to `path`.
pub fn write_file(path: &Path, text: &str) -> Result<(), AppError> {
    std::fs::write(path, text).map_err(AppError::io(path))
}
