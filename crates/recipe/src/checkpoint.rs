//! Checkpoints: every finished case written at once, so that a run
//! interrupted by Ctrl-C, a crash or a killed batch job resumes where it
//! stopped.
//!
//! A checkpoint is a directory beside the results (`NAME.checkpoint/`): a
//! `key` file naming what the cases belong to (the recipe's text, its seed,
//! the shard and equifinal's version, hashed), and one file per finished
//! case, each written atomically and carrying a checksum of its result. A
//! case whose file is missing, truncated, corrupted or from another key is
//! run again, never trusted. Cases are independent (each has its own seed),
//! so a resumed run's results equal an uninterrupted run's, timing aside.

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::{CaseResult, LoadedRecipe, RecipeError, Shard};

/// 64-bit FNV-1a of `bytes` (also the case name's hash in [`case_seed`](crate::case_seed)).
pub(crate) fn fnv1a(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// One finished case on disk.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    /// The checkpoint's key.
    key: String,
    /// Index of the case in this run's share of the plan.
    index: usize,
    /// The case's name.
    name: String,
    /// FNV-1a (hex) of `result`.
    checksum: String,
    /// The stored value (a case's result), as JSON text.
    result: String,
}

/// The checkpoint directory of one run (a recipe, seed, shard and version).
#[derive(Debug, Clone)]
pub struct Checkpoint {
    dir: PathBuf,
    key: String,
}

/// What opening a checkpoint found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Opened {
    /// No checkpoint was there: a fresh run.
    Fresh,
    /// A checkpoint of the same run: its finished cases will be reused.
    Resumed,
    /// A checkpoint of another run (the recipe, its seed, the shard or the
    /// version changed) was removed: a fresh run, and why.
    Replaced(String),
}

impl Checkpoint {
    /// The checkpoint of `recipe` (its `shard`, run with `settings` that
    /// change results, e.g. a budget) in `dir`, created if missing; one left
    /// by another run is removed.
    ///
    /// # Errors
    /// If the directory cannot be read, removed or created.
    pub fn open(
        dir: &Path,
        recipe: &LoadedRecipe,
        shard: Option<Shard>,
        settings: &str,
    ) -> Result<(Self, Opened), RecipeError> {
        let shard = shard.map_or("all".to_string(), |s| format!("{}/{}", s.index, s.count));
        let identity = format!(
            "equifinal {}\nseed {}\nshard {shard}\nsettings {settings}\n{}",
            env!("CARGO_PKG_VERSION"),
            recipe.recipe.seed,
            recipe.text
        );
        let key = format!("{:016x}", fnv1a(identity.as_bytes()));
        let io = |e: std::io::Error| RecipeError::Io {
            path: dir.to_path_buf(),
            source: e,
        };
        let key_file = dir.join("key");
        let opened = match std::fs::read_to_string(&key_file) {
            Ok(k) if k.trim() == key => Opened::Resumed,
            Ok(_) => {
                std::fs::remove_dir_all(dir).map_err(io)?;
                Opened::Replaced(
                    "the recipe, its seed, the shard, the budget or equifinal's version changed since it was written"
                        .into(),
                )
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                if dir.exists() {
                    std::fs::remove_dir_all(dir).map_err(io)?;
                    Opened::Replaced("it has no key file".into())
                } else {
                    Opened::Fresh
                }
            }
            Err(e) => return Err(io(e)),
        };
        if opened != Opened::Resumed {
            equifinal_core::fs::write_atomic(&key_file, format!("{key}\n").as_bytes())
                .map_err(io)?;
        }
        Ok((
            Checkpoint {
                dir: dir.to_path_buf(),
                key,
            },
            opened,
        ))
    }

    /// The checkpoint's directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    fn file(&self, index: usize) -> PathBuf {
        self.dir.join(format!("case-{index:05}.json"))
    }

    /// The stored result of case `index` named `name`, if a sound record of
    /// this run holds it (anything else is ignored, and the case rerun).
    pub fn load(&self, index: usize, name: &str) -> Option<CaseResult> {
        self.load_value::<CaseResult>(index, name)
            .filter(|c| c.name == name)
    }

    /// Writes the result of case `index`, atomically.
    ///
    /// # Errors
    /// If the file cannot be written.
    pub fn save(&self, index: usize, result: &CaseResult) -> Result<(), RecipeError> {
        self.save_value(index, &result.name, result)
    }

    /// The value stored for unit of work `index` named `name` (a study's
    /// own kind of record: a grid profile and its replays, say), if a sound
    /// record of this run holds it.
    pub fn load_value<T: DeserializeOwned>(&self, index: usize, name: &str) -> Option<T> {
        let text = std::fs::read_to_string(self.file(index)).ok()?;
        let r: Record = serde_json::from_str(&text).ok()?;
        let sound = r.key == self.key
            && r.index == index
            && r.name == name
            && r.checksum == format!("{:016x}", fnv1a(r.result.as_bytes()));
        if !sound {
            return None;
        }
        serde_json::from_str(&r.result).ok()
    }

    /// Writes `value` for unit of work `index` named `name`, atomically.
    ///
    /// # Errors
    /// If the file cannot be written.
    pub fn save_value<T: Serialize>(
        &self,
        index: usize,
        name: &str,
        value: &T,
    ) -> Result<(), RecipeError> {
        let text = serde_json::to_string(value).expect("a checkpoint record serialises");
        let record = Record {
            key: self.key.clone(),
            index,
            name: name.to_string(),
            checksum: format!("{:016x}", fnv1a(text.as_bytes())),
            result: text,
        };
        let path = self.file(index);
        let json = serde_json::to_string(&record).expect("a record serialises");
        equifinal_core::fs::write_atomic(&path, json.as_bytes())
            .map_err(|source| RecipeError::Io { path, source })
    }

    /// Removes the checkpoint (once the results file is written).
    ///
    /// # Errors
    /// If the directory cannot be removed.
    pub fn remove(self) -> Result<(), RecipeError> {
        std::fs::remove_dir_all(&self.dir).map_err(|source| RecipeError::Io {
            path: self.dir.clone(),
            source,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fnv1a_is_the_published_function() {
        // Test vectors of the FNV reference implementation.
        assert_eq!(fnv1a(b""), 0xcbf2_9ce4_8422_2325);
        assert_eq!(fnv1a(b"a"), 0xaf63_dc4c_8601_ec8c);
    }
}
