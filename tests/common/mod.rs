//! Helpers shared by the end-to-end tests.

use std::path::{Path, PathBuf};

/// A fresh temporary directory, removed when dropped, so a test run leaves
/// nothing behind.
pub struct TempDir(pub PathBuf);

impl TempDir {
    /// `equifinal-TAG-PID` in the system's temporary directory, empty.
    pub fn new(tag: &str) -> Self {
        let dir = std::env::temp_dir().join(format!("equifinal-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        TempDir(dir)
    }
}

impl std::ops::Deref for TempDir {
    type Target = Path;
    fn deref(&self) -> &Path {
        &self.0
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}
