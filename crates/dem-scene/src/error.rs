//! The one error of the scene layer: what is wrong with the input, or what failed.

/// A scene that cannot be built, or a build that failed. Every message says what,
/// where (file:line:column and key, when it comes from a file) and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SceneError {
    /// Bad input: a scene, a material or calibration file, a domain file.
    #[error("{0}")]
    Input(String),
    /// The work failed on good input (a packing that did not converge).
    #[error("{0}")]
    Failure(String),
    /// Stopped by the caller (`build_sample_until`) before anything was built.
    #[error("{0}")]
    Interrupted(String),
}

impl From<dem_io::IoError> for SceneError {
    fn from(e: dem_io::IoError) -> Self {
        match e {
            dem_io::IoError::Input(m) => SceneError::Input(m),
            dem_io::IoError::Write(m) => SceneError::Failure(m),
        }
    }
}
