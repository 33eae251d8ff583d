//! A parsed config file: its TOML value tree, an index from key paths to byte spans, `--set`
//! overrides, and typed deserialization that collects every problem it can find.
//!
//! Implements: the "report ALL problems" rule of `ctl validate` (issue #2, section 3). serde stops
//! at the first error, so [`Document::decode`] repairs the tree and tries again: an unknown key is
//! removed, a value of the wrong type is removed, and a missing required key is filled with a
//! placeholder of the right type. Each repaired path is *poisoned*, so the semantic checks that
//! run on the (then typed) config do not report follow-on problems under it.
//!
//! Problems are first recorded against a key path ([`Issue`]); [`Document::locate`] turns a path
//! into `file:line:col` and a span, falling back to the nearest enclosing table when the path is
//! not written in the file (a defaulted or missing key).

use super::error::{ConfigError, ConfigErrors};
use super::overrides;
use serde::de::DeserializeOwned;
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use toml::de::{DeTable, DeValue};
use toml::{Spanned, Table, Value};

/// Upper bound on repair rounds per file, so a pathological file cannot loop for long.
const MAX_REPAIRS: usize = 256;

/// Syntax errors shown per file (a non-TOML file can have one per line).
const MAX_SYNTAX_ERRORS: usize = 10;

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub(crate) enum Seg {
    /// Table key.
    Key(String),
    /// Array index (0-based).
    Index(usize),
}

impl From<&str> for Seg {
    fn from(k: &str) -> Self {
        Seg::Key(k.to_owned())
    }
}

impl From<&String> for Seg {
    fn from(k: &String) -> Self {
        Seg::Key(k.clone())
    }
}

impl From<usize> for Seg {
    fn from(i: usize) -> Self {
        Seg::Index(i)
    }
}

/// A path from the document root to a key or array element, e.g. `actuators[3].joint`.
#[derive(Debug, Clone, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub(crate) struct KeyPath(pub(crate) Vec<Seg>);

impl KeyPath {
    /// The empty path (document root).
    pub(crate) fn root() -> Self {
        Self(Vec::new())
    }

    /// This path extended by one step.
    pub(crate) fn join(&self, seg: impl Into<Seg>) -> Self {
        let mut v = self.0.clone();
        v.push(seg.into());
        Self(v)
    }

    /// True if `prefix` is this path or one of its ancestors.
    pub(crate) fn starts_with(&self, prefix: &KeyPath) -> bool {
        self.0.starts_with(&prefix.0)
    }

    /// This path cut after its last key (drops trailing array indices).
    fn up_to_last_key(&self) -> KeyPath {
        let mut v = self.0.clone();
        while matches!(v.last(), Some(Seg::Index(_))) {
            v.pop();
        }
        KeyPath(v)
    }
}

impl fmt::Display for KeyPath {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, s) in self.0.iter().enumerate() {
            match s {
                Seg::Key(k) if i == 0 => write!(f, "{k}")?,
                Seg::Key(k) => write!(f, ".{k}")?,
                Seg::Index(n) => write!(f, "[{n}]")?,
            }
        }
        Ok(())
    }
}

/// Builds a [`KeyPath`] from keys (`&str`, `&String`) and indices (`usize`).
macro_rules! kp {
    ($($seg:expr),* $(,)?) => {
        $crate::config::document::KeyPath(vec![$($crate::config::document::Seg::from($seg)),*])
    };
}
pub(crate) use kp;

/// Which part of a `key = value` pair a problem points at.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum At {
    /// The key (unknown names, unknown keys).
    Key,
    /// The value (wrong type, out of range, ...).
    Value,
}

/// A problem recorded against a key path, before it is located in the text.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Issue {
    pub(crate) path: KeyPath,
    pub(crate) at: At,
    pub(crate) message: String,
    pub(crate) expected: Option<String>,
}

/// Byte spans of one entry: its key (absent for array elements) and its value.
#[derive(Debug, Clone)]
struct Spans {
    key: Option<Range<usize>>,
    value: Range<usize>,
}

/// A config file parsed into a TOML tree, with spans and overrides.
#[derive(Debug, Clone)]
pub(crate) struct Document {
    /// The file as given (used in messages).
    pub(crate) file: PathBuf,
    /// Directory relative paths in this file are resolved against.
    pub(crate) dir: PathBuf,
    /// The file's text.
    pub(crate) text: Arc<str>,
    /// The value tree (after overrides).
    pub(crate) table: Table,
    spans: HashMap<KeyPath, Spans>,
    /// Overridden paths with the `--set` text that set them.
    overrides: Vec<(KeyPath, String)>,
}

/// Result of [`Document::decode`].
#[derive(Debug)]
pub(crate) struct Decoded<T> {
    /// The typed value, if the tree could be decoded (possibly after repairs).
    pub(crate) value: Option<T>,
    /// Problems found while decoding.
    pub(crate) issues: Vec<Issue>,
    /// Paths whose content was repaired; checks must not report problems under them.
    pub(crate) poisoned: Vec<KeyPath>,
}

impl Document {
    /// Reads and parses `file`. Unreadable files, non-UTF-8 content and TOML syntax errors are
    /// returned as errors (all syntax errors the parser can recover from).
    pub(crate) fn read(file: &Path) -> Result<Self, ConfigErrors> {
        let bytes = match std::fs::read(file) {
            Ok(b) => b,
            Err(e) => {
                let what = if file.is_dir() {
                    "is a folder, not a file".to_owned()
                } else if e.kind() == std::io::ErrorKind::NotFound {
                    "file not found".to_owned()
                } else {
                    format!("cannot read file: {e}")
                };
                return Err(single(ConfigError::whole_file(file, what)));
            }
        };
        let text = match String::from_utf8(bytes) {
            Ok(t) => t,
            Err(e) => {
                let at = e.utf8_error().valid_up_to();
                let mut err = ConfigError::whole_file(
                    file,
                    format!("file is not UTF-8 text (invalid byte at offset {at})"),
                );
                err.expected = Some("expected a TOML text file".to_owned());
                return Err(single(err));
            }
        };
        Self::parse(file.to_path_buf(), text)
    }

    /// Parses `text` as the content of `file`.
    pub(crate) fn parse(file: PathBuf, text: String) -> Result<Self, ConfigErrors> {
        let dir = file
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_else(|| PathBuf::from("."));
        let dir = if dir.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            dir
        };
        let text: Arc<str> = Arc::from(text);
        let mut doc = Document {
            file,
            dir,
            text: text.clone(),
            table: Table::new(),
            spans: HashMap::new(),
            overrides: Vec::new(),
        };

        let (parsed, syntax) = DeTable::parse_recoverable(&text);
        if !syntax.is_empty() {
            let mut errors = ConfigErrors::default();
            let total = syntax.len();
            for e in syntax.into_iter().take(MAX_SYNTAX_ERRORS) {
                let span = e.span().filter(|s| s.start <= text.len());
                let (message, expected) = split_message(e.message());
                errors
                    .errors
                    .push(doc.error_at(span, format!("syntax: {message}"), expected));
            }
            errors.sort();
            if total > MAX_SYNTAX_ERRORS {
                let mut more = ConfigError::whole_file(
                    &doc.file,
                    format!("{} more syntax errors not shown", total - MAX_SYNTAX_ERRORS),
                );
                more.expected = Some("expected a TOML file".to_owned());
                errors.errors.push(more);
            }
            errors.sources.insert(doc.file.clone(), text.clone());
            return Err(errors);
        }

        index_table(parsed.get_ref(), &KeyPath::root(), &mut doc.spans);
        match <Table as serde::Deserialize>::deserialize(toml::de::Deserializer::from(parsed)) {
            Ok(t) => doc.table = t,
            Err(e) => {
                let span = e.span();
                let (message, expected) = split_message(e.message());
                let mut errors = single(doc.error_at(span, message, expected));
                errors.sources.insert(doc.file.clone(), text.clone());
                return Err(errors);
            }
        }
        Ok(doc)
    }

    /// Applies `--set key.path=value` overrides (see [`overrides`]). Returns one error per
    /// override that cannot be applied (bad path syntax, path through a non-table value, ...).
    pub(crate) fn apply_overrides(&mut self, sets: &[(String, String)]) -> Vec<ConfigError> {
        let mut errors = Vec::new();
        for (key, value) in sets {
            let text = format!("{key}={value}");
            match overrides::apply(&mut self.table, key, value) {
                Ok(path) => self.overrides.push((path, text)),
                Err(msg) => {
                    let mut e =
                        ConfigError::whole_file(&self.file, format!("in `--set {text}`: {msg}"));
                    e.expected = Some("expected `--set key.path=value`".to_owned());
                    errors.push(e);
                }
            }
        }
        errors
    }

    /// True if the value at `path` (or an ancestor) was set by `--set`.
    pub(crate) fn is_overridden(&self, path: &KeyPath) -> bool {
        self.overrides.iter().any(|(p, _)| path.starts_with(p))
    }

    /// Deserializes the tree into `T`, collecting every problem (see the module docs).
    pub(crate) fn decode<T: DeserializeOwned>(&self) -> Decoded<T> {
        let mut table = self.table.clone();
        let mut issues: Vec<Issue> = Vec::new();
        let mut poisoned: Vec<KeyPath> = Vec::new();
        let mut seen: HashSet<(KeyPath, String)> = HashSet::new();
        let is_poisoned =
            |poisoned: &[KeyPath], p: &KeyPath| poisoned.iter().any(|q| p.starts_with(q));

        for _ in 0..MAX_REPAIRS {
            let failure = match try_decode::<T>(&table) {
                Ok(v) => {
                    return Decoded {
                        value: Some(v),
                        issues,
                        poisoned,
                    }
                }
                Err(f) => f,
            };
            if !seen.insert((failure.path.clone(), failure.raw.clone())) {
                break; // no progress
            }
            let (message, expected) = split_message(&failure.raw);
            match &failure.kind {
                FailKind::UnknownKey => {
                    if !is_poisoned(&poisoned, &failure.path) {
                        issues.push(Issue {
                            path: failure.path.clone(),
                            at: At::Key,
                            message,
                            expected,
                        });
                    }
                    if !remove_at(&mut table, &failure.path) {
                        break;
                    }
                }
                FailKind::MissingKey(key) => {
                    let missing = failure.path.join(key.as_str());
                    if !is_poisoned(&poisoned, &missing) {
                        issues.push(Issue {
                            path: failure.path.clone(),
                            at: At::Value,
                            message,
                            expected,
                        });
                    }
                    if !fill_placeholder::<T>(&mut table, &failure.path, key) {
                        break;
                    }
                    poisoned.push(missing);
                }
                FailKind::Other => {
                    if !is_poisoned(&poisoned, &failure.path) {
                        issues.push(Issue {
                            path: failure.path.clone(),
                            at: At::Value,
                            message,
                            expected,
                        });
                    }
                    let target = failure.path.up_to_last_key();
                    if target.0.is_empty() || !remove_at(&mut table, &target) {
                        break;
                    }
                    poisoned.push(target);
                }
            }
        }
        Decoded {
            value: None,
            issues,
            poisoned,
        }
    }

    /// Turns an issue into a located error: the override that set the path, else the span of
    /// the key or value at the path, else the nearest enclosing entry written in the file.
    pub(crate) fn locate(&self, issue: &Issue) -> ConfigError {
        if let Some((_, text)) = self.overrides.iter().find(|(p, _)| {
            // At or under an overridden value, or an unknown key on the way to one.
            issue.path.starts_with(p) || (p.starts_with(&issue.path) && issue.at == At::Key)
        }) {
            let mut e = ConfigError::whole_file(
                &self.file,
                format!("in `--set {text}`: {}", issue.message),
            );
            e.expected.clone_from(&issue.expected);
            return e;
        }
        let mut path = issue.path.0.as_slice();
        let mut exact = true;
        loop {
            if let Some(s) = self.spans.get(&KeyPath(path.to_vec())) {
                let span = match (exact, issue.at, &s.key) {
                    (true, At::Key, Some(k)) => k.clone(),
                    _ => s.value.clone(),
                };
                return self.error_at(Some(span), issue.message.clone(), issue.expected.clone());
            }
            if path.is_empty() {
                break;
            }
            path = &path[..path.len() - 1];
            exact = false;
        }
        self.error_at(None, issue.message.clone(), issue.expected.clone())
    }

    /// An error at `span` (line 1, column 1 and no span if `None` or empty).
    fn error_at(
        &self,
        span: Option<Range<usize>>,
        message: String,
        expected: Option<String>,
    ) -> ConfigError {
        let span = span.filter(|s| s.end > s.start || s.start > 0);
        let (line, col) = match &span {
            Some(s) => line_col(&self.text, s.start),
            None => (1, 1),
        };
        ConfigError {
            file: self.file.clone(),
            line,
            col,
            span,
            message,
            expected,
        }
    }
}

/// A `ConfigErrors` holding one error.
pub(crate) fn single(e: ConfigError) -> ConfigErrors {
    ConfigErrors {
        errors: vec![e],
        sources: Default::default(),
    }
}

/// 1-based line and character column of byte `offset` in `text`.
pub(crate) fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let col = text[line_start..offset].chars().count() + 1;
    (line, col)
}

/// Records the spans of every entry of `table` (recursively) under `path`.
fn index_table(table: &DeTable<'_>, path: &KeyPath, out: &mut HashMap<KeyPath, Spans>) {
    for (key, value) in table.iter() {
        let p = path.join(key.get_ref().as_ref());
        out.insert(
            p.clone(),
            Spans {
                key: Some(key.span()),
                value: value.span(),
            },
        );
        index_value(value, &p, out);
    }
}

fn index_value(value: &Spanned<DeValue<'_>>, path: &KeyPath, out: &mut HashMap<KeyPath, Spans>) {
    match value.get_ref() {
        DeValue::Table(t) => index_table(t, path, out),
        DeValue::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                let p = path.join(i);
                out.insert(
                    p.clone(),
                    Spans {
                        key: None,
                        value: item.span(),
                    },
                );
                index_value(item, &p, out);
            }
        }
        _ => {}
    }
}

/// What kind of serde failure a decode attempt hit.
#[derive(Debug)]
enum FailKind {
    UnknownKey,
    MissingKey(String),
    Other,
}

#[derive(Debug)]
struct Failure {
    path: KeyPath,
    raw: String,
    kind: FailKind,
}

fn try_decode<T: DeserializeOwned>(table: &Table) -> Result<T, Failure> {
    serde_path_to_error::deserialize::<_, T>(Value::Table(table.clone())).map_err(|e| {
        let path = KeyPath(
            e.path()
                .iter()
                .filter_map(|s| match s {
                    serde_path_to_error::Segment::Map { key } => Some(Seg::Key(key.clone())),
                    serde_path_to_error::Segment::Seq { index } => Some(Seg::Index(*index)),
                    _ => None,
                })
                .collect(),
        );
        // toml's value deserializer appends "\nin `key`" context lines; the path has that.
        let raw = e.inner().to_string();
        let raw = raw.lines().next().unwrap_or("").trim().to_owned();
        let kind = if raw.starts_with("unknown field `") {
            FailKind::UnknownKey
        } else if let Some(rest) = raw.strip_prefix("missing field `") {
            FailKind::MissingKey(rest.split('`').next().unwrap_or("").to_owned())
        } else {
            FailKind::Other
        };
        Failure { path, raw, kind }
    })
}

/// Mutable access to the value at `path` (the root table if `path` is empty).
fn value_at_mut<'a>(table: &'a mut Table, path: &[Seg]) -> Option<&'a mut Value> {
    let (first, rest) = path.split_first()?;
    let Seg::Key(k) = first else { return None };
    let mut cur = table.get_mut(k)?;
    for seg in rest {
        cur = match (seg, cur) {
            (Seg::Key(k), Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

fn table_at_mut<'a>(table: &'a mut Table, path: &[Seg]) -> Option<&'a mut Table> {
    if path.is_empty() {
        return Some(table);
    }
    match value_at_mut(table, path)? {
        Value::Table(t) => Some(t),
        _ => None,
    }
}

/// Removes the key at `path` (which must end in a key). Returns false if nothing was removed.
fn remove_at(table: &mut Table, path: &KeyPath) -> bool {
    let Some((Seg::Key(last), parent)) = path.0.split_last() else {
        return false;
    };
    table_at_mut(table, parent).is_some_and(|t| t.remove(last).is_some())
}

/// Inserts a placeholder for the missing key `key` of the table at `parent`, trying values of
/// each TOML type until `T` no longer fails at that key. Returns false if none works.
fn fill_placeholder<T: DeserializeOwned>(table: &mut Table, parent: &KeyPath, key: &str) -> bool {
    let target = parent.join(key);
    let mut candidates: Vec<Value> = vec![
        Value::Integer(0),
        Value::String(String::new()),
        Value::Boolean(false),
        Value::Array(Vec::new()),
        Value::Array(vec![Value::Integer(0); 3]),
        Value::Table(Table::new()),
    ];
    let mut tried = 0;
    while tried < candidates.len() {
        let candidate = candidates[tried].clone();
        tried += 1;
        let mut trial = table.clone();
        let Some(t) = table_at_mut(&mut trial, &parent.0) else {
            return false;
        };
        t.insert(key.to_owned(), candidate);
        match try_decode::<T>(&trial) {
            Ok(_) => {
                *table = trial;
                return true;
            }
            Err(f) => {
                let same_missing =
                    matches!(&f.kind, FailKind::MissingKey(k) if k == key) && f.path == *parent;
                if !f.path.starts_with(&target) && !same_missing {
                    *table = trial;
                    return true;
                }
                // An enum: the message lists the accepted variants; try the first one.
                if let Some(variant) = first_variant(&f.raw) {
                    let v = Value::String(variant);
                    if !candidates.contains(&v) {
                        candidates.push(v);
                    }
                }
            }
        }
    }
    false
}

/// The first backticked name after "expected" in a serde "unknown variant" message.
fn first_variant(raw: &str) -> Option<String> {
    if !raw.starts_with("unknown variant") {
        return None;
    }
    let rest = raw.split(", expected ").nth(1)?;
    let rest = rest.strip_prefix("one of ").unwrap_or(rest);
    let name = rest.strip_prefix('`')?.split('`').next()?;
    Some(name.to_owned())
}

/// Splits a serde/toml message "what, expected X" into ("what", Some("expected X")), and words
/// it for config users (keys, not fields; "a number", not "f64").
pub(crate) fn split_message(raw: &str) -> (String, Option<String>) {
    let raw = raw.lines().next().unwrap_or("").trim();
    let (head, expected) = match raw.split_once(", expected ") {
        Some((h, e)) => (h.to_owned(), Some(e.to_owned())),
        None => match raw.split_once(", there are no fields") {
            Some((h, _)) => (h.to_owned(), Some("no keys here".to_owned())),
            None => (raw.to_owned(), None),
        },
    };
    let head = head.replacen("unknown field", "unknown key", 1).replacen(
        "missing field",
        "missing key",
        1,
    );
    let expected = expected.map(|e| {
        let e = match e.as_str() {
            "f64" | "f32" => "a number".to_owned(),
            "u8" | "u16" | "u32" | "u64" | "usize" => "a non-negative integer".to_owned(),
            "i8" | "i16" | "i32" | "i64" | "isize" => "an integer".to_owned(),
            _ => e,
        };
        format!("expected {e}")
    });
    (head, expected)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Item {
        name: String,
        gain: f64,
        point: [f64; 3],
    }

    #[derive(Debug, Deserialize)]
    #[serde(rename_all = "snake_case")]
    #[allow(dead_code)]
    enum Mode {
        Fast,
        Slow,
    }

    #[derive(Debug, Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Root {
        title: String,
        mode: Mode,
        #[serde(default)]
        items: Vec<Item>,
    }

    fn doc(text: &str) -> Document {
        Document::parse(PathBuf::from("t.toml"), text.to_owned()).expect("parses")
    }

    #[test]
    fn line_col_counts_lines_and_chars() {
        let t = "a = 1\nbé = 2\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 6), (2, 1));
        // 'é' is two bytes but one column.
        assert_eq!(line_col(t, 9), (2, 3));
    }

    #[test]
    fn decode_reports_every_problem_not_just_the_first() {
        let d = doc(concat!(
            "title = 3\n",
            "mode = \"fast\"\n",
            "colour = \"red\"\n",
            "[[items]]\n",
            "name = \"a\"\n",
            "gian = 1.0\n",
            "point = [0, 0]\n",
        ));
        let out = d.decode::<Root>();
        assert!(out.value.is_none() || !out.issues.is_empty());
        let msgs: Vec<String> = out
            .issues
            .iter()
            .map(|i| format!("{}: {}", i.path, i.message))
            .collect();
        assert!(
            msgs.contains(&"title: invalid type: integer `3`".to_owned()),
            "{msgs:?}"
        );
        assert!(
            msgs.contains(&"colour: unknown key `colour`".to_owned()),
            "{msgs:?}"
        );
        assert!(
            msgs.contains(&"items[0].gian: unknown key `gian`".to_owned()),
            "{msgs:?}"
        );
        assert!(
            msgs.contains(&"items[0].point: invalid length 2".to_owned()),
            "{msgs:?}"
        );
        assert!(
            msgs.contains(&"items[0]: missing key `gain`".to_owned()),
            "{msgs:?}"
        );
        // The wrongly typed `title` must not also be reported as missing.
        assert_eq!(
            msgs.iter().filter(|m| m.contains("title")).count(),
            1,
            "{msgs:?}"
        );
        assert_eq!(out.issues.len(), 5, "{msgs:?}");
    }

    #[test]
    fn missing_enum_key_is_filled_and_decoding_continues() {
        let d = doc("title = \"x\"\n[[items]]\nname = 1\ngain = 1\npoint = [1,2,3]\n");
        let out = d.decode::<Root>();
        let msgs: Vec<String> = out.issues.iter().map(|i| i.message.clone()).collect();
        assert!(msgs.contains(&"missing key `mode`".to_owned()), "{msgs:?}");
        assert!(
            msgs.contains(&"invalid type: integer `1`".to_owned()),
            "{msgs:?}"
        );
        assert_eq!(out.issues.len(), 2);
    }

    #[test]
    fn locate_points_at_key_or_value() {
        let text =
            "title = \"x\"\nmode = \"fast\"\n[[items]]\nname = \"a\"\ngain = -1\npoint = [1,2,3]\n";
        let d = doc(text);
        let e = d.locate(&Issue {
            path: kp!["items", 0usize, "gain"],
            at: At::Value,
            message: "m".into(),
            expected: None,
        });
        assert_eq!((e.line, e.col), (5, 8));
        assert_eq!(&text[e.span.clone().expect("span")], "-1");
        let e = d.locate(&Issue {
            path: kp!["items", 0usize, "gain"],
            at: At::Key,
            message: "m".into(),
            expected: None,
        });
        assert_eq!(&text[e.span.clone().expect("span")], "gain");
        // A defaulted key falls back to its enclosing table header.
        let e = d.locate(&Issue {
            path: kp!["items", 0usize, "radius"],
            at: At::Value,
            message: "m".into(),
            expected: None,
        });
        assert_eq!(&text[e.span.clone().expect("span")], "[[items]]");
        assert_eq!(e.line, 3);
    }

    #[test]
    fn syntax_errors_are_located() {
        let err = Document::parse(PathBuf::from("s.toml"), "a = 1\nb = \nc = 2\n".into())
            .expect_err("syntax error");
        assert!(!err.errors.is_empty());
        assert_eq!(err.errors[0].line, 2);
        assert!(err.errors[0].message.starts_with("syntax: "));
    }

    #[test]
    fn split_message_words_serde_errors_for_users() {
        assert_eq!(
            split_message("invalid type: string \"a\", expected f64"),
            (
                "invalid type: string \"a\"".into(),
                Some("expected a number".into())
            )
        );
        assert_eq!(
            split_message("unknown field `x`, expected `a` or `b`\nin `t`"),
            ("unknown key `x`".into(), Some("expected `a` or `b`".into()))
        );
        assert_eq!(
            first_variant("unknown variant ``, expected `fast` or `slow`"),
            Some("fast".into())
        );
        assert_eq!(
            first_variant("unknown variant ``, expected one of `a`, `b`, `c`"),
            Some("a".into())
        );
    }
}
