//! Loads config files and the files they reference, once each, keeping every file's problems
//! with that file.
//!
//! Implements: path resolution relative to the referencing file (issue #2, section 2) and the
//! file bookkeeping behind `ctl validate`: a task names robot and gains files; each referenced
//! file is loaded once, reported under its own name, and the referencing key gets one problem
//! saying the reference is broken.

use super::document::{single, Document};
use super::error::{ConfigError, ConfigErrors};
use super::gains::{self, GainsConfig};
use super::robot::{self, absolute, RobotConfig};
use super::task::{self, LoadedTask};
use std::collections::HashMap;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

/// The three kinds of config file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum ConfigKind {
    /// `robots/<name>.toml`.
    Robot,
    /// `tasks/<name>.toml`.
    Task,
    /// `gains/<name>.toml`.
    Gains,
}

impl ConfigKind {
    /// "robot", "task" or "gains".
    pub fn noun(self) -> &'static str {
        match self {
            ConfigKind::Robot => "robot",
            ConfigKind::Task => "task",
            ConfigKind::Gains => "gains",
        }
    }
}

/// A successfully loaded file.
#[derive(Debug, Clone)]
pub(crate) enum Loaded {
    Robot(Box<RobotConfig>),
    Task(Box<LoadedTask>),
    Gains(Box<GainsConfig>),
    /// A task with `model = "lcs"` ([`super::lcs`]).
    LcsTask(Box<super::lcs::LcsTaskConfig>),
}

/// One file seen by the loader.
#[derive(Debug, Clone)]
pub(crate) struct Entry {
    /// Path as shown to the user.
    pub(crate) shown: PathBuf,
    /// Kind it was loaded as (None: could not tell).
    pub(crate) kind: Option<ConfigKind>,
    /// Its own problems (not those of files it references).
    pub(crate) errors: Vec<ConfigError>,
    /// Its text, if it could be read.
    pub(crate) source: Option<Arc<str>>,
    /// The loaded value, if it has no problems (and its references have none).
    pub(crate) value: Option<Loaded>,
}

/// Why a reference to another file could not be followed: (message, expected).
pub(crate) type RefProblem = (String, String);

/// Loads files once each (keyed by absolute path) and remembers their problems.
#[derive(Debug, Default)]
pub(crate) struct Loader {
    pub(crate) entries: Vec<Entry>,
    index: HashMap<PathBuf, usize>,
}

impl Loader {
    /// Loads `shown` as `kind` (applying `overrides` if it is a task) unless already loaded.
    /// Returns the entry index.
    pub(crate) fn load(
        &mut self,
        shown: &Path,
        kind: ConfigKind,
        overrides: &[(String, String)],
    ) -> usize {
        let key = absolute(shown);
        if let Some(&i) = self.index.get(&key) {
            return i;
        }
        let i = self.entries.len();
        self.entries.push(Entry {
            shown: shown.to_path_buf(),
            kind: Some(kind),
            errors: Vec::new(),
            source: None,
            value: None,
        });
        self.index.insert(key, i);

        let mut doc = match Document::read(shown) {
            Ok(d) => d,
            Err(e) => {
                self.set_errors(i, e);
                return i;
            }
        };
        self.entries[i].source = Some(doc.text.clone());
        let mut errors = doc.apply_overrides(overrides);
        let value = if errors.is_empty() {
            let (value, own) = match kind {
                ConfigKind::Robot => {
                    let (v, e) = robot::check(&doc);
                    (v.map(|v| Loaded::Robot(Box::new(v))), e)
                }
                ConfigKind::Gains => {
                    let (v, e) = gains::check(&doc, self);
                    (v.map(|v| Loaded::Gains(Box::new(v))), e)
                }
                ConfigKind::Task if super::lcs::is_lcs(&doc) => {
                    let (v, e) = super::lcs::check(&doc);
                    (v.map(|v| Loaded::LcsTask(Box::new(v))), e)
                }
                ConfigKind::Task => {
                    let (v, e) = task::check(&doc, self);
                    (v.map(|v| Loaded::Task(Box::new(v))), e)
                }
            };
            errors.extend(own);
            value
        } else {
            None
        };
        errors.sort_by_key(|e| (e.line, e.col));
        self.entries[i].errors = errors;
        self.entries[i].value = value;
        i
    }

    /// Records a file that could not be classified, with its problems.
    pub(crate) fn record_unclassified(&mut self, shown: &Path, errors: ConfigErrors) {
        let key = absolute(shown);
        if self.index.contains_key(&key) {
            return;
        }
        let i = self.entries.len();
        self.entries.push(Entry {
            shown: shown.to_path_buf(),
            kind: None,
            errors: Vec::new(),
            source: None,
            value: None,
        });
        self.index.insert(key, i);
        self.set_errors(i, errors);
    }

    fn set_errors(&mut self, i: usize, e: ConfigErrors) {
        let entry = &mut self.entries[i];
        entry.source = e.sources.get(&entry.shown).cloned().or(entry.source.take());
        entry.errors = e.errors;
    }

    /// Follows a reference from a file: loads `shown` as `kind` and returns its value, or the
    /// problem to report at the referencing key.
    pub(crate) fn reference(
        &mut self,
        shown: &Path,
        kind: ConfigKind,
    ) -> Result<Loaded, RefProblem> {
        let noun = kind.noun();
        let name = shown.display();
        if !shown.is_file() {
            return Err((
                format!("{noun} file `{name}` not found"),
                "a path relative to the file that names it".to_owned(),
            ));
        }
        let i = self.load(shown, kind, &[]);
        let entry = &self.entries[i];
        if entry.kind != Some(kind) {
            let other = entry.kind.map_or("unclassified", ConfigKind::noun);
            return Err((
                format!("`{name}` is used as a {other} file elsewhere, not as a {noun} file"),
                format!("a {noun} file"),
            ));
        }
        match &entry.value {
            Some(v) => Ok(v.clone()),
            None if entry.errors.is_empty() => Err((
                format!("{noun} file `{name}` refers back to a file being loaded"),
                "no reference cycles".to_owned(),
            )),
            None => {
                let n = entry.errors.len();
                Err((
                    format!(
                        "{noun} file `{name}` has {n} problem{}",
                        if n == 1 { "" } else { "s" }
                    ),
                    format!("a valid {noun} file; its problems are reported under its name"),
                ))
            }
        }
    }

    /// Loads a referenced robot file.
    pub(crate) fn robot(&mut self, shown: &Path) -> Result<RobotConfig, RefProblem> {
        match self.reference(shown, ConfigKind::Robot)? {
            Loaded::Robot(r) => Ok(*r),
            _ => Err(("not a robot file".into(), "a robot file".into())),
        }
    }

    /// Loads a referenced gains file.
    pub(crate) fn gains(&mut self, shown: &Path) -> Result<GainsConfig, RefProblem> {
        match self.reference(shown, ConfigKind::Gains)? {
            Loaded::Gains(g) => Ok(*g),
            _ => Err(("not a gains file".into(), "a gains file".into())),
        }
    }

    /// All problems of all entries, with their sources.
    pub(crate) fn all_errors(&self) -> ConfigErrors {
        let mut out = ConfigErrors::default();
        for e in &self.entries {
            if !e.errors.is_empty() {
                out.errors.extend(e.errors.iter().cloned());
                if let Some(s) = &e.source {
                    out.sources.insert(e.shown.clone(), s.clone());
                }
            }
        }
        out
    }

    /// Loads `shown` as `kind` with a fresh loader and returns its value or every problem found
    /// in it and the files it references.
    pub(crate) fn load_one(
        shown: &Path,
        kind: ConfigKind,
        overrides: &[(String, String)],
    ) -> Result<Loaded, ConfigErrors> {
        let mut loader = Loader::default();
        let i = loader.load(shown, kind, overrides);
        match loader.entries[i].value.clone() {
            Some(v) => Ok(v),
            None => {
                let errors = loader.all_errors();
                if errors.is_empty() {
                    Err(single(ConfigError::whole_file(
                        shown,
                        "could not be loaded",
                    )))
                } else {
                    Err(errors)
                }
            }
        }
    }
}

/// `base.join(rel)` with `.` and `name/..` removed lexically (for display and lookup).
pub(crate) fn join_normalized(base: &Path, rel: &Path) -> PathBuf {
    let joined = base.join(rel);
    let mut out = PathBuf::new();
    for c in joined.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                let last_is_normal =
                    matches!(out.components().next_back(), Some(Component::Normal(_)));
                if last_is_normal {
                    out.pop();
                } else {
                    out.push("..");
                }
            }
            other => out.push(other.as_os_str()),
        }
    }
    if out.as_os_str().is_empty() {
        out.push(".");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joins_and_normalizes() {
        assert_eq!(
            join_normalized(Path::new("tasks"), Path::new("../robots/a.toml")),
            PathBuf::from("robots/a.toml")
        );
        assert_eq!(
            join_normalized(Path::new("."), Path::new("./a.toml")),
            PathBuf::from("a.toml")
        );
        assert_eq!(
            join_normalized(Path::new("../x"), Path::new("../../y.toml")),
            PathBuf::from("../../y.toml")
        );
        assert_eq!(
            join_normalized(Path::new("/w/tasks"), Path::new("/abs/r.toml")),
            PathBuf::from("/abs/r.toml")
        );
    }
}
