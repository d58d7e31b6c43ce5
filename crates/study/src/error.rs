//! The error of this crate: where in the study file (file, line, column) and what was
//! wrong, or which result file could not be read back.

use std::fmt;

/// A position in a study file, 1-based, as editors count (columns in characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    pub line: usize,
    pub column: usize,
}

impl Location {
    /// The line and column of byte offset `offset` in `text` (clamped to the text).
    pub fn of(text: &str, offset: usize) -> Self {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        let before = &text[..offset];
        let line = before.matches('\n').count() + 1;
        let line_start = before.rfind('\n').map_or(0, |i| i + 1);
        let column = before[line_start..].chars().count() + 1;
        Self { line, column }
    }
}

/// Everything that can go wrong in this crate.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum StudyError {
    /// The study file does not parse or does not describe a valid study.
    #[error("{file}:{}:{}: {message}", location.line, location.column)]
    Spec {
        file: String,
        location: Location,
        message: String,
    },
    /// A results table (a shard's or a checkpoint's) that cannot be read back.
    #[error("{file}: {message}")]
    Results { file: String, message: String },
    /// A figure whose data the model cannot compute (a hysteresis loop).
    #[error("figure `{figure}`: {source}")]
    Figure {
        figure: String,
        source: Box<ridelab_model::ModelError>,
    },
    /// A figure whose simulation failed (a road PSD or road standard deviation).
    #[error("figure `{figure}`: {source}")]
    Simulation {
        figure: String,
        source: Box<ridelab_sim::SimError>,
    },
}

/// Collects the context a spec error needs: the file's name and text.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Source<'a> {
    pub file: &'a str,
    pub text: &'a str,
}

impl Source<'_> {
    pub fn error(&self, offset: usize, message: impl fmt::Display) -> StudyError {
        StudyError::Spec {
            file: self.file.to_string(),
            location: Location::of(self.text, offset),
            message: message.to_string(),
        }
    }
}
