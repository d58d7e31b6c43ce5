//! `manifest.json`: what made a run's outputs (ridelab version, the study file and its
//! SHA-256, seed, shard), what they hold (points, evaluations and how they ended) and
//! which files belong to it. It holds no clock time, so the same study file gives the same
//! manifest byte for byte; a run's duration goes to the separate `timing.json`.

use serde::{Deserialize, Serialize};

use crate::collect::CaseCounts;
use crate::study::{Shard, Study};
use crate::StudyError;

/// The ridelab version that writes manifests and checkpoints.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// A shard as the manifest records it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardTag {
    pub index: usize,
    pub count: usize,
}

/// The manifest of a run, a shard or a merge. Unknown fields are ignored when reading, so
/// that the manifests of earlier versions (with their `time_seconds`) still identify
/// their run.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Manifest {
    pub ridelab_version: String,
    pub study: String,
    pub study_file: String,
    pub results_sha256: String,
    pub study_sha256: String,
    pub seed: u64,
    pub points: usize,
    pub cases: Vec<String>,
    pub evaluations: usize,
    pub converged: usize,
    pub not_converged: usize,
    pub failed: usize,
    /// `None` for a whole run or a merge.
    pub shard: Option<ShardTag>,
    /// The output files of the run, beside `manifest.json` itself.
    pub files: Vec<String>,
}

impl Manifest {
    /// The manifest of `study`'s outputs.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        study: &Study,
        study_file: &str,
        study_sha256: &str,
        points: usize,
        total: CaseCounts,
        shard: Shard,
        results_sha256: &str,
        files: Vec<String>,
    ) -> Self {
        Self {
            ridelab_version: VERSION.to_string(),
            study: study.name.clone(),
            study_file: study_file.to_string(),
            results_sha256: results_sha256.to_string(),
            study_sha256: study_sha256.to_string(),
            seed: study.seed,
            points,
            cases: study.cases.iter().map(|c| c.name()).collect(),
            evaluations: total.evaluations,
            converged: total.converged,
            not_converged: total.not_converged(),
            failed: total.failed,
            shard: (!shard.is_all()).then_some(ShardTag {
                index: shard.index,
                count: shard.count,
            }),
            files,
        }
    }

    /// The shard this manifest describes (the whole plan for `None`).
    pub fn shard(&self) -> Shard {
        self.shard.map_or(Shard::ALL, |s| Shard {
            index: s.index,
            count: s.count,
        })
    }

    /// Pretty JSON with a final newline.
    pub fn to_json(&self) -> Vec<u8> {
        // A struct of strings and integers always serializes.
        let mut s = serde_json::to_string_pretty(self).unwrap_or_default();
        s.push('\n');
        s.into_bytes()
    }

    /// Reads a manifest.
    ///
    /// # Errors
    ///
    /// [`StudyError::Results`] naming the file for text that is not a manifest.
    pub fn from_json(file: &str, text: &str) -> Result<Self, StudyError> {
        serde_json::from_str(text).map_err(|e| StudyError::Results {
            file: file.to_string(),
            message: format!("not a ridelab manifest: {e}"),
        })
    }
}
