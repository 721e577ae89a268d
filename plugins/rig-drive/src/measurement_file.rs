//! Reading and writing measurement files.
//!
//! Apart from the records in `measurement.rs` because these return a
//! [`RigError`], and [`RigError::Aborted`] carries a [`Measurement`]: with
//! them there, the two modules would depend on each other.

use std::path::Path;

use crate::RigError;
use crate::measurement::Measurement;

impl Measurement {
    /// Writes the measurement as pretty JSON, atomically: a temporary file in
    /// the same directory, synced, then renamed over `path`.
    ///
    /// # Errors
    /// [`RigError::File`] if the directory or file cannot be written.
    pub fn write_atomic(&self, path: &Path) -> Result<(), RigError> {
        let err = |source| RigError::File {
            path: path.to_path_buf(),
            source,
        };
        let text = serde_json::to_string_pretty(self).map_err(|e| err(e.into()))? + "\n";
        equifinal_core::fs::write_atomic(path, text.as_bytes()).map_err(err)
    }

    /// Reads a measurement file.
    ///
    /// # Errors
    /// [`RigError::File`] if it cannot be read or parsed.
    pub fn read(path: &Path) -> Result<Self, RigError> {
        let err = |source| RigError::File {
            path: path.to_path_buf(),
            source,
        };
        let text = std::fs::read_to_string(path).map_err(err)?;
        serde_json::from_str(&text).map_err(|e| err(e.into()))
    }
}
