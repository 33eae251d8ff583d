//! Config errors: one located problem ([`ConfigError`]) and the list a load returns
//! ([`ConfigErrors`]).
//!
//! Implements: the error shape of `ctl validate` (issue #2, section 3):
//! `file:line:col: what is wrong (what was expected)` plus the byte span of the offending text,
//! so the CLI can show it underlined. Rendering lives in [`super::report`].

use std::collections::BTreeMap;
use std::fmt;
use std::ops::Range;
use std::path::PathBuf;
use std::sync::Arc;

/// One problem found in a config file, located in the file's text.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The file the problem is in (as given by the user, or resolved from a reference).
    pub file: PathBuf,
    /// 1-based line of the start of `span`; 0 when the problem has no place in the file
    /// (unreadable file, `--set` override).
    pub line: usize,
    /// 1-based column (in characters) of the start of `span`; 0 when `line` is 0.
    pub col: usize,
    /// Byte range of the offending text in the file, if there is one.
    pub span: Option<Range<usize>>,
    /// What is wrong.
    pub message: String,
    /// What was expected instead, if that can be said.
    pub expected: Option<String>,
}

impl ConfigError {
    /// A problem with the file as a whole (cannot be read, not text, ...): no line or span.
    pub fn whole_file(file: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self {
            file: file.into(),
            line: 0,
            col: 0,
            span: None,
            message: message.into(),
            expected: None,
        }
    }
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if self.line > 0 {
            write!(f, ":{}:{}", self.line, self.col)?;
        }
        write!(f, ": {}", self.message)?;
        if let Some(expected) = &self.expected {
            write!(f, " ({expected})")?;
        }
        Ok(())
    }
}

/// Every problem found while loading a config (and the files it references), with the text of
/// each file involved so the problems can be shown in context.
#[derive(Debug, Clone, Default, thiserror::Error)]
#[non_exhaustive]
pub struct ConfigErrors {
    /// The problems, sorted by file, then position.
    pub errors: Vec<ConfigError>,
    /// Text of each file that has problems (absent for files that could not be read).
    pub sources: BTreeMap<PathBuf, Arc<str>>,
}

impl ConfigErrors {
    /// Number of problems.
    pub fn len(&self) -> usize {
        self.errors.len()
    }

    /// True if there are no problems.
    pub fn is_empty(&self) -> bool {
        self.errors.is_empty()
    }

    /// Adds the problems (and sources) of `other`, skipping exact duplicates.
    pub fn extend(&mut self, other: ConfigErrors) {
        for e in other.errors {
            if !self.errors.contains(&e) {
                self.errors.push(e);
            }
        }
        self.sources.extend(other.sources);
    }

    /// Sorts the problems by file, line and column.
    pub(crate) fn sort(&mut self) {
        self.errors
            .sort_by(|a, b| (&a.file, a.line, a.col).cmp(&(&b.file, b.line, b.col)));
    }
}

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}
