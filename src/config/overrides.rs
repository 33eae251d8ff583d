//! `--set key.path=value` overrides, applied to a file's TOML tree before it is deserialized.
//!
//! Implements: the override mechanism of issue #2 (section 2, `ctl run --set`), after Drake's
//! `--scenario_text` layering (shared/design/ecosystem.md §3.1).
//!
//! * The key path is dotted TOML keys; a segment may be `"quoted"` (to contain dots), and array
//!   elements are addressed as `boxes[0]` or `boxes.0`.
//! * The value is parsed as a TOML value (`0.002`, `true`, `[1, 2]`, `{ x = 1 }`, `"text"`); if it
//!   does not parse, it is taken as a bare string (`--set controller.kind=none`).
//! * Missing intermediate tables are created. Whether a key is allowed is decided afterwards by
//!   the schema: an unknown key set by `--set` is reported as such, naming the override.

use super::document::{KeyPath, Seg};
use toml::{Table, Value};

/// One segment of an override path as written.
#[derive(Debug, Clone, PartialEq, Eq)]
enum RawSeg {
    /// A bare key; if it is all digits and the container is an array, it is an index.
    Bare(String),
    /// A quoted key (always a key).
    Quoted(String),
    /// `[n]`.
    Index(usize),
}

/// Parses a dotted key path such as `world.boxes[0].mu` or `initial.q."odd.name"`.
fn parse_key_path(key: &str) -> Result<Vec<RawSeg>, String> {
    let mut segs = Vec::new();
    let mut chars = key.trim().chars().peekable();
    let mut expect_key = true;
    while let Some(&c) = chars.peek() {
        match c {
            '.' => {
                if expect_key {
                    return Err(format!("empty key in path `{key}`"));
                }
                chars.next();
                expect_key = true;
            }
            '[' => {
                if expect_key && !segs.is_empty() {
                    return Err(format!("`[` must follow a key in path `{key}`"));
                }
                chars.next();
                let digits: String = chars.by_ref().take_while(|&c| c != ']').collect();
                let index = digits
                    .trim()
                    .parse::<usize>()
                    .map_err(|_| format!("`[{digits}]` is not an array index in path `{key}`"))?;
                segs.push(RawSeg::Index(index));
                expect_key = false;
            }
            '"' => {
                if !expect_key {
                    return Err(format!("missing `.` before `\"` in path `{key}`"));
                }
                chars.next();
                let mut name = String::new();
                let mut closed = false;
                for c in chars.by_ref() {
                    if c == '"' {
                        closed = true;
                        break;
                    }
                    name.push(c);
                }
                if !closed {
                    return Err(format!("unclosed quote in path `{key}`"));
                }
                segs.push(RawSeg::Quoted(name));
                expect_key = false;
            }
            _ => {
                if !expect_key {
                    return Err(format!("missing `.` in path `{key}`"));
                }
                let mut name = String::new();
                while let Some(&c) = chars.peek() {
                    if c == '.' || c == '[' {
                        break;
                    }
                    if !(c.is_ascii_alphanumeric() || c == '_' || c == '-') {
                        return Err(format!("character `{c}` in path `{key}` needs quotes"));
                    }
                    name.push(c);
                    chars.next();
                }
                segs.push(RawSeg::Bare(name));
                expect_key = false;
            }
        }
    }
    if segs.is_empty() || expect_key {
        return Err(format!("empty key in path `{key}`"));
    }
    Ok(segs)
}

/// Parses an override value as TOML, falling back to the raw text as a string.
pub(crate) fn parse_value(text: &str) -> Value {
    match toml::from_str::<Table>(&format!("v = {text}")) {
        Ok(mut t) if t.len() == 1 => t.remove("v").unwrap_or_else(|| Value::String(text.into())),
        _ => Value::String(text.to_owned()),
    }
}

/// Checks the syntax of a `--set` key path (whether it fits a task is checked when it is
/// applied to one): bare or quoted keys separated by dots, array indices like `[0]`.
pub(crate) fn check_path(key: &str) -> Result<(), String> {
    parse_key_path(key).map(|_| ())
}

/// Sets `key` (dotted path) to `value` (TOML text) in `table`. Returns the resolved path.
pub(crate) fn apply(table: &mut Table, key: &str, value: &str) -> Result<KeyPath, String> {
    let segs = parse_key_path(key)?;
    let new = parse_value(value);
    // Work on a copy so a failed override leaves no half-created tables behind.
    let mut root = Value::Table(table.clone());
    let mut walked = KeyPath::root();
    set(&mut root, &segs, new, &mut walked)?;
    if let Value::Table(t) = root {
        *table = t;
    }
    Ok(walked)
}

fn set(cur: &mut Value, segs: &[RawSeg], new: Value, walked: &mut KeyPath) -> Result<(), String> {
    let Some((seg, rest)) = segs.split_first() else {
        *cur = new;
        return Ok(());
    };
    let here = if walked.0.is_empty() {
        "the file".to_owned()
    } else {
        format!("`{walked}`")
    };
    match cur {
        Value::Table(t) => {
            let k = match seg {
                RawSeg::Bare(k) | RawSeg::Quoted(k) => k.clone(),
                RawSeg::Index(i) => {
                    return Err(format!(
                        "{here} is a table, not an array; `[{i}]` does not apply"
                    ))
                }
            };
            walked.0.push(Seg::Key(k.clone()));
            let child = t.entry(k).or_insert_with(|| Value::Table(Table::new()));
            set(child, rest, new, walked)
        }
        Value::Array(a) => {
            let i = match seg {
                RawSeg::Index(i) => *i,
                RawSeg::Bare(k) if k.chars().all(|c| c.is_ascii_digit()) => k
                    .parse()
                    .map_err(|_| format!("`{k}` is not an array index"))?,
                RawSeg::Bare(k) | RawSeg::Quoted(k) => {
                    return Err(format!(
                        "{here} is an array; `{k}` must be an index like `[0]`"
                    ))
                }
            };
            let len = a.len();
            let child = a
                .get_mut(i)
                .ok_or_else(|| format!("{here} has {len} element(s); index {i} is out of range"))?;
            walked.0.push(Seg::Index(i));
            set(child, rest, new, walked)
        }
        other => {
            let name = match seg {
                RawSeg::Bare(k) | RawSeg::Quoted(k) => format!("`{k}`"),
                RawSeg::Index(i) => format!("`[{i}]`"),
            };
            Err(format!(
                "{here} is a {}, so it has no {name}",
                other.type_str()
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Table {
        toml::from_str(text).expect("valid TOML")
    }

    #[test]
    fn values_parse_as_toml_or_fall_back_to_strings() {
        assert_eq!(parse_value("0.002"), Value::Float(0.002));
        assert_eq!(parse_value("7"), Value::Integer(7));
        assert_eq!(parse_value("true"), Value::Boolean(true));
        assert_eq!(parse_value("\"quoted\""), Value::String("quoted".into()));
        assert_eq!(parse_value("none"), Value::String("none".into()));
        assert_eq!(
            parse_value("../robots/x.toml"),
            Value::String("../robots/x.toml".into())
        );
        assert_eq!(
            parse_value("[1, 2.5]"),
            Value::Array(vec![Value::Integer(1), Value::Float(2.5)])
        );
        let t = parse_value("{ base_z = 1.0 }");
        assert_eq!(t.get("base_z"), Some(&Value::Float(1.0)));
        // A second key smuggled in after a newline is not accepted as TOML.
        assert_eq!(parse_value("1\nx = 2"), Value::String("1\nx = 2".into()));
    }

    #[test]
    fn sets_existing_and_creates_missing_tables() {
        let mut t = table("[sim]\ndt = 0.001\n");
        let p = apply(&mut t, "sim.dt", "0.002").expect("applies");
        assert_eq!(p.to_string(), "sim.dt");
        assert_eq!(t["sim"]["dt"], Value::Float(0.002));
        apply(&mut t, "sim.seed", "3").expect("applies");
        assert_eq!(t["sim"]["seed"], Value::Integer(3));
        apply(&mut t, "initial.q.base_z", "1.1").expect("creates tables");
        assert_eq!(t["initial"]["q"]["base_z"], Value::Float(1.1));
    }

    #[test]
    fn addresses_array_elements_both_ways() {
        let mut t = table("[[world.boxes]]\nmu = 0.5\n[[world.boxes]]\nmu = 0.6\n");
        let p = apply(&mut t, "world.boxes[1].mu", "0.9").expect("applies");
        assert_eq!(p.to_string(), "world.boxes[1].mu");
        assert_eq!(t["world"]["boxes"][1]["mu"], Value::Float(0.9));
        apply(&mut t, "world.boxes.0.mu", "0.1").expect("applies");
        assert_eq!(t["world"]["boxes"][0]["mu"], Value::Float(0.1));
        let e = apply(&mut t, "world.boxes[2].mu", "1").expect_err("out of range");
        assert!(e.contains("index 2 is out of range"), "{e}");
    }

    #[test]
    fn quoted_keys_may_contain_dots() {
        let mut t = Table::new();
        let p = apply(&mut t, "initial.q.\"a.b\"", "1").expect("applies");
        assert_eq!(p.0.last(), Some(&Seg::Key("a.b".into())));
        assert_eq!(t["initial"]["q"]["a.b"], Value::Integer(1));
    }

    #[test]
    fn rejects_paths_through_scalars_and_bad_syntax() {
        let mut t = table("duration = 1.0\n");
        let e = apply(&mut t, "duration.x", "1").expect_err("through a float");
        assert!(e.contains("`duration` is a float, so it has no `x`"), "{e}");
        assert!(apply(&mut t, "", "1").is_err());
        assert!(apply(&mut t, "a..b", "1").is_err());
        assert!(apply(&mut t, "a.", "1").is_err());
        assert!(apply(&mut t, "a b", "1").is_err());
        assert!(apply(&mut t, "a[x]", "1").is_err());
        // Nothing was changed by the failed overrides.
        assert_eq!(t, table("duration = 1.0\n"));
    }
}
