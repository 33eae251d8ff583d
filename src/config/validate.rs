//! `ctl validate` as a library function: check robot, task and gains files (or folders of them)
//! and report every problem of every file.
//!
//! Implements: issue #2, section 3. A file's kind comes from its folder (`robots/`, `tasks/`,
//! `gains/`) or, elsewhere, from a top-level key (`urdf`: robot; `duration`, `sim`, `world`,
//! `initial`, `controller`: task; `osc`, `c3`, `gait`: gains). Files a task or gains file
//! references are checked too and reported under their own names.

use super::document::{single, Document};
use super::error::{ConfigError, ConfigErrors};
use super::loader::{ConfigKind, Loader};
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How deep folders are searched for `.toml` files.
const MAX_DEPTH: usize = 16;

/// The result of checking one file.
#[derive(Debug, Clone)]
pub struct FileReport {
    /// The file, as given or as referenced.
    pub path: PathBuf,
    /// What it was checked as (None: could not tell, or not a file).
    pub kind: Option<ConfigKind>,
    /// Its problems, by position.
    pub errors: Vec<ConfigError>,
    /// Its text, if it could be read (for showing the problems in context).
    pub source: Option<Arc<str>>,
}

/// The result of `ctl validate`.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// One entry per file checked, in the order checked.
    pub files: Vec<FileReport>,
    /// Problems with the given paths themselves (not found, folder without `.toml` files).
    pub path_errors: Vec<ConfigError>,
    /// Sweep files (`sweeps/`), checked by the caller with the task they name (`ctl sweep`'s
    /// plan check sits above the config layer); see [`Report::add_sweep`].
    pub sweeps: Vec<FileReport>,
}

impl Report {
    /// Total number of problems.
    pub fn problem_count(&self) -> usize {
        self.path_errors.len()
            + self
                .files
                .iter()
                .chain(&self.sweeps)
                .map(|f| f.errors.len())
                .sum::<usize>()
    }

    /// Records a checked sweep file and its problems (with the sources to show them).
    pub fn add_sweep(&mut self, path: &Path, errors: ConfigErrors) {
        let source = errors
            .sources
            .get(path)
            .cloned()
            .or_else(|| errors.sources.values().next().cloned());
        self.sweeps.push(FileReport {
            path: path.to_path_buf(),
            kind: None,
            errors: errors.errors,
            source,
        });
    }

    /// True if no file has a problem.
    pub fn is_clean(&self) -> bool {
        self.problem_count() == 0
    }

    /// All problems, with the sources needed to show them.
    pub fn errors(&self) -> ConfigErrors {
        let mut out = ConfigErrors::default();
        out.errors.extend(self.path_errors.iter().cloned());
        for f in self.files.iter().chain(&self.sweeps) {
            out.errors.extend(f.errors.iter().cloned());
            if let (false, Some(s)) = (f.errors.is_empty(), &f.source) {
                out.sources.insert(f.path.clone(), s.clone());
            }
        }
        out
    }

    /// One line: `checked 12 files (5 robots, 2 tasks, 5 gains): no problems`.
    pub fn summary(&self) -> String {
        let count = |k: Option<ConfigKind>| self.files.iter().filter(|f| f.kind == k).count();
        let mut parts = Vec::new();
        for (kind, one, many) in [
            (Some(ConfigKind::Robot), "robot", "robots"),
            (Some(ConfigKind::Task), "task", "tasks"),
            (Some(ConfigKind::Gains), "gains", "gains"),
            (None, "unclassified", "unclassified"),
        ] {
            match count(kind) {
                0 => {}
                1 => parts.push(format!("1 {one}")),
                n => parts.push(format!("{n} {many}")),
            }
        }
        match self.sweeps.len() {
            0 => {}
            1 => parts.push("1 sweep".to_owned()),
            n => parts.push(format!("{n} sweeps")),
        }
        let n = self.files.len() + self.sweeps.len();
        let files = if n == 1 { "file" } else { "files" };
        let kinds = if parts.is_empty() {
            String::new()
        } else {
            format!(" ({})", parts.join(", "))
        };
        let problems = self.problem_count();
        let bad = self
            .files
            .iter()
            .chain(&self.sweeps)
            .filter(|f| !f.errors.is_empty())
            .count()
            + self.path_errors.len();
        let result = match problems {
            0 => "no problems".to_owned(),
            1 => "1 problem".to_owned(),
            p if bad == 1 => format!("{p} problems in 1 file"),
            p => format!("{p} problems in {bad} files"),
        };
        format!("checked {n} {files}{kinds}: {result}")
    }
}

/// Checks one file or folder (see [`validate_paths`]).
pub fn validate_path(path: &Path) -> Report {
    validate_paths(&[path.to_path_buf()])
}

/// Checks the given files and folders (a folder means every `.toml` file below it). Never
/// panics; unreadable paths are reported as problems.
pub fn validate_paths(paths: &[PathBuf]) -> Report {
    let mut loader = Loader::default();
    let mut path_errors: Vec<ConfigError> = Vec::new();
    for path in paths {
        if path.is_dir() {
            let mut files = Vec::new();
            collect_tomls(path, 0, &mut files);
            if files.is_empty() {
                path_errors.push(ConfigError::whole_file(
                    path,
                    "folder contains no .toml files",
                ));
            }
            for f in files {
                check_file(&mut loader, &f);
            }
        } else if path.exists() {
            check_file(&mut loader, path);
        } else {
            path_errors.push(ConfigError::whole_file(path, "file or folder not found"));
        }
    }
    let files = loader
        .entries
        .into_iter()
        .map(|e| FileReport {
            path: e.shown,
            kind: e.kind,
            errors: e.errors,
            source: e.source,
        })
        .collect();
    Report {
        files,
        path_errors,
        sweeps: Vec::new(),
    }
}

/// Checks one file as the kind its folder or keys say.
fn check_file(loader: &mut Loader, path: &Path) {
    match detect_kind(path) {
        Ok(kind) => {
            loader.load(path, kind, &[]);
        }
        Err(errors) => loader.record_unclassified(path, errors),
    }
}

/// The kind of a config file: by folder name, else by top-level keys.
pub(crate) fn detect_kind(path: &Path) -> Result<ConfigKind, ConfigErrors> {
    let folder = path
        .parent()
        .and_then(Path::file_name)
        .and_then(|n| n.to_str());
    match folder {
        Some("robots") => return Ok(ConfigKind::Robot),
        Some("tasks") => return Ok(ConfigKind::Task),
        Some("gains") => return Ok(ConfigKind::Gains),
        _ => {}
    }
    let doc = Document::read(path)?;
    let has = |k: &str| doc.table.contains_key(k);
    if has("urdf") {
        Ok(ConfigKind::Robot)
    } else if ["duration", "sim", "world", "initial", "controller"]
        .iter()
        .any(|k| has(k))
    {
        Ok(ConfigKind::Task)
    } else if ["osc", "c3", "gait"].iter().any(|k| has(k)) {
        Ok(ConfigKind::Gains)
    } else {
        let mut e = ConfigError::whole_file(
            path,
            if doc.table.is_empty() {
                "empty file: cannot tell whether it is a robot, task or gains file"
            } else {
                "cannot tell whether this is a robot, task or gains file"
            },
        );
        e.expected = Some(
            "expected a file in robots/, tasks/, gains/ or sweeps/, or a top-level `urdf` \
             (robot), `duration` (task), `osc`/`c3` (gains) or `task` (sweep) key"
                .to_owned(),
        );
        let mut errors = single(e);
        errors.sources.insert(path.to_path_buf(), doc.text.clone());
        Err(errors)
    }
}

/// Every `.toml` file under `dir`, sorted, skipping hidden entries.
pub(crate) fn collect_tomls(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    if depth > MAX_DEPTH {
        return;
    }
    let Ok(read) = std::fs::read_dir(dir) else {
        return;
    };
    let mut entries: Vec<PathBuf> = read.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let hidden = p
            .file_name()
            .and_then(|n| n.to_str())
            .is_some_and(|n| n.starts_with('.'));
        if hidden {
            continue;
        }
        if p.is_dir() {
            collect_tomls(&p, depth + 1, out);
        } else if p.extension().is_some_and(|e| e == "toml") {
            out.push(p);
        }
    }
}
