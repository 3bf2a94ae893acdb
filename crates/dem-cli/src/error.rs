//! Errors of the command line and the exit code each one gives.
//!
//! | exit code | meaning |
//! |---|---|
//! | 0 | success |
//! | 1 | `dem inspect`: at least one check failed |
//! | 2 | bad input: flags, configuration, input files (nothing was written) |
//! | 3 | the work itself failed: an output file could not be written, a run went unstable |
//! | 130 | stopped by Ctrl-C (a run: resumable; a packing: nothing written) |

use std::fmt;

/// Raised by Ctrl-C; a run polls it between steps, a packing between iterations.
pub static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Set when standard error is a terminal and `-q` was not given: the long phases
/// without a progress bar of their own (a scene's packing, a campaign's or study's
/// runs) then say how far they are.
pub static PROGRESS: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Exit code of a run stopped by Ctrl-C (resumable), as a shell reports SIGINT.
pub const EXIT_INTERRUPTED: i32 = 130;

/// A failure the CLI reports to its user.
#[derive(Debug)]
pub enum CliError {
    /// Bad input: the message says what, where and what is allowed.
    Input(String),
    /// Checks ran and at least one failed.
    ChecksFailed {
        /// How many failed.
        failed: usize,
        /// Of how many.
        total: usize,
    },
    /// Writing output or computing failed.
    Failure(String),
    /// Stopped by Ctrl-C before anything was written.
    Interrupted(String),
}

impl CliError {
    /// The process exit code of this error (README, "Exit codes").
    pub fn exit_code(&self) -> i32 {
        match self {
            CliError::ChecksFailed { .. } => 1,
            CliError::Input(_) => 2,
            CliError::Failure(_) => 3,
            CliError::Interrupted(_) => EXIT_INTERRUPTED,
        }
    }
}

impl fmt::Display for CliError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CliError::Input(m) | CliError::Failure(m) | CliError::Interrupted(m) => f.write_str(m),
            CliError::ChecksFailed { failed, total } => {
                write!(f, "{failed} of {total} checks failed")
            }
        }
    }
}

impl std::error::Error for CliError {}

impl From<dem_io::h5::H5Error> for CliError {
    fn from(e: dem_io::h5::H5Error) -> Self {
        CliError::Input(e.0)
    }
}

impl From<dem_io::IoError> for CliError {
    fn from(e: dem_io::IoError) -> Self {
        match e {
            dem_io::IoError::Input(m) => CliError::Input(m),
            dem_io::IoError::Write(m) => CliError::Failure(m),
        }
    }
}

impl From<dem_scene::SceneError> for CliError {
    fn from(e: dem_scene::SceneError) -> Self {
        match e {
            dem_scene::SceneError::Input(m) => CliError::Input(m),
            dem_scene::SceneError::Failure(m) => CliError::Failure(m),
            dem_scene::SceneError::Interrupted(m) => CliError::Interrupted(m),
        }
    }
}
