//! Semantic checks on typed configs: ranges, lengths, names; problems are recorded against key
//! paths and skipped under paths that deserialization had to repair.
//!
//! Implements: the value checks of `ctl validate` (issue #2, section 3): gains and weights >= 0,
//! 0 < mu, u_min <= u_max, dt > 0, durations > 0, rotor inertia >= 0, vector lengths, names.

use super::document::{At, Issue, KeyPath, Seg};

/// Collects [`Issue`]s from semantic checks.
#[derive(Debug)]
pub(crate) struct Checker {
    issues: Vec<Issue>,
    poisoned: Vec<KeyPath>,
}

impl Checker {
    /// A checker that drops problems under any of `poisoned` (paths repaired while decoding).
    pub(crate) fn new(poisoned: Vec<KeyPath>) -> Self {
        Self {
            issues: Vec::new(),
            poisoned,
        }
    }

    /// Records a problem at `path`.
    pub(crate) fn error(
        &mut self,
        path: KeyPath,
        at: At,
        message: impl Into<String>,
        expected: Option<String>,
    ) {
        if self.poisoned.iter().any(|p| path.starts_with(p)) {
            return;
        }
        let issue = Issue {
            path,
            at,
            message: message.into(),
            expected,
        };
        if !self.issues.contains(&issue) {
            self.issues.push(issue);
        }
    }

    /// Records a problem with the value at `path`, with an "expected ..." phrase.
    pub(crate) fn value(
        &mut self,
        path: KeyPath,
        message: impl Into<String>,
        expected: impl Into<String>,
    ) {
        self.error(
            path,
            At::Value,
            message,
            Some(format!("expected {}", expected.into())),
        );
    }

    /// True if decoding repaired `path` or an ancestor: its value is a placeholder, so checks
    /// that depend on it should be skipped.
    pub(crate) fn is_poisoned(&self, path: &KeyPath) -> bool {
        self.poisoned.iter().any(|p| path.starts_with(p))
    }

    /// The problems found, in the order found.
    pub(crate) fn into_issues(self) -> Vec<Issue> {
        self.issues
    }

    /// Requires `v > 0` (and finite).
    pub(crate) fn positive(&mut self, path: KeyPath, v: f64) {
        let name = display_name(&path);
        if !v.is_finite() {
            self.value(
                path,
                format!("{name} = {v} is not finite"),
                format!("{name} > 0"),
            );
        } else if v <= 0.0 {
            self.value(
                path,
                format!("{name} = {v} is not positive"),
                format!("{name} > 0"),
            );
        }
    }

    /// Requires `v >= 0` (and finite).
    pub(crate) fn non_negative(&mut self, path: KeyPath, v: f64) {
        let name = display_name(&path);
        if !v.is_finite() {
            self.value(
                path,
                format!("{name} = {v} is not finite"),
                format!("{name} >= 0"),
            );
        } else if v < 0.0 {
            self.value(
                path,
                format!("{name} = {v} is negative"),
                format!("{name} >= 0"),
            );
        }
    }

    /// Requires a finite value.
    pub(crate) fn finite(&mut self, path: KeyPath, v: f64) {
        if !v.is_finite() {
            let name = display_name(&path);
            self.value(
                path,
                format!("{name} = {v} is not finite"),
                "a finite number",
            );
        }
    }

    /// Requires every element of the array at `path` to be `>= 0`.
    pub(crate) fn all_non_negative(&mut self, path: &KeyPath, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.non_negative(path.join(i), v);
        }
    }

    /// Requires every element of the array at `path` to be finite.
    pub(crate) fn all_finite(&mut self, path: &KeyPath, values: &[f64]) {
        for (i, &v) in values.iter().enumerate() {
            self.finite(path.join(i), v);
        }
    }

    /// Requires the array at `path` to have `want` elements; `what` says what they index.
    pub(crate) fn length(&mut self, path: KeyPath, got: usize, want: usize, what: &str) {
        if got != want {
            let name = path.to_string();
            self.value(
                path,
                format!(
                    "{name} has {got} entr{}",
                    if got == 1 { "y" } else { "ies" }
                ),
                format!("{want}, one per {what}"),
            );
        }
    }

    /// Requires `name` to be one of `known`: "unknown {what} `name` (expected {among}; did you
    /// mean ...?)".
    pub(crate) fn known_name<'a>(
        &mut self,
        path: KeyPath,
        at: At,
        name: &str,
        known: impl Iterator<Item = &'a str> + Clone,
        (what, among): (&str, &str),
    ) -> bool {
        if known.clone().any(|k| k == name) {
            return true;
        }
        let hint = closest(name, known)
            .map(|c| format!("; did you mean `{c}`?"))
            .unwrap_or_default();
        self.error(
            path,
            at,
            format!("unknown {what} `{name}`"),
            Some(format!("expected {among}{hint}")),
        );
        false
    }

    /// Requires the names at `list[i].<field>` (or `list[i]` if `field` is "") to be unique.
    pub(crate) fn unique<'a>(
        &mut self,
        list: &KeyPath,
        field: &str,
        names: impl Iterator<Item = &'a str>,
        what: &str,
    ) {
        let mut seen: Vec<&str> = Vec::new();
        for (i, n) in names.enumerate() {
            if seen.contains(&n) {
                let at = if field.is_empty() {
                    list.join(i)
                } else {
                    list.join(i).join(field)
                };
                self.value(
                    at,
                    format!("{what} `{n}` is listed twice"),
                    format!("each {what} once"),
                );
            }
            seen.push(n);
        }
    }
}

/// The name shown in messages: the last key and any indices after it (`kp[2]`).
/// A key directly inside a table (not an array element) is qualified by that table's key:
/// `sim.dt`, `mu.tray_ee`, but `gear_ratio` for `actuators[2].gear_ratio`.
pub(crate) fn display_name(path: &KeyPath) -> String {
    let segs = &path.0;
    let Some(last) = segs.iter().rposition(|s| matches!(s, Seg::Key(_))) else {
        return path.to_string();
    };
    let start = match last.checked_sub(1).map(|i| &segs[i]) {
        Some(Seg::Key(_)) => last - 1,
        _ => last,
    };
    KeyPath(segs[start..].to_vec()).to_string()
}

/// The candidate closest to `name` by edit distance, if close enough to be a likely typo.
pub(crate) fn closest<'a>(
    name: &str,
    candidates: impl Iterator<Item = &'a str>,
) -> Option<&'a str> {
    let limit = (name.chars().count() / 3).max(2);
    candidates
        .map(|c| (edit_distance(name, c), c))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c)
}

/// Levenshtein distance in characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    let mut cur = vec![0; b.len() + 1];
    for (i, ca) in a.chars().enumerate() {
        cur[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::document::kp;

    #[test]
    fn edit_distance_and_suggestions() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        let names = ["hip_roll_left", "hip_yaw_left", "knee_left"];
        assert_eq!(
            closest("hip_rol_left", names.iter().copied()),
            Some("hip_roll_left")
        );
        assert_eq!(closest("completely_else", names.iter().copied()), None);
    }

    #[test]
    fn display_names_qualify_table_keys_only() {
        assert_eq!(display_name(&kp!["duration"]), "duration");
        assert_eq!(display_name(&kp!["c3", "mu", "tray_ee"]), "mu.tray_ee");
        assert_eq!(
            display_name(&kp!["actuators", 2usize, "gear_ratio"]),
            "gear_ratio"
        );
        assert_eq!(
            display_name(&kp!["osc", "objectives", 0usize, "kp", 1usize]),
            "kp[1]"
        );
    }

    #[test]
    fn range_checks_record_paths_and_skip_poisoned() {
        let mut c = Checker::new(vec![kp!["bad"]]);
        c.positive(kp!["sim", "dt"], -0.001);
        c.positive(kp!["sim", "dt2"], 0.5);
        c.non_negative(kp!["bad", "x"], -1.0);
        c.all_non_negative(&kp!["kp"], &[1.0, -2.0]);
        let issues = c.into_issues();
        assert_eq!(issues.len(), 2);
        assert_eq!(issues[0].message, "sim.dt = -0.001 is not positive");
        assert_eq!(issues[0].expected.as_deref(), Some("expected sim.dt > 0"));
        assert_eq!(issues[1].path.to_string(), "kp[1]");
        assert_eq!(issues[1].message, "kp[1] = -2 is negative");
    }
}
