//! Layering (DEVELOPERS.md, architecture.md): lower layers never import higher ones. Scans
//! `src/**.rs` for `crate::X` references and fails on an edge not in the table below.

use std::collections::BTreeMap;
use std::path::Path;

/// For each top-level module, the crate modules it may use.
fn allowed() -> BTreeMap<&'static str, &'static [&'static str]> {
    BTreeMap::from([
        ("model", &[][..]),
        ("log", &[][..]),
        // The plant seam's object tracker and the robot link differentiate free-body poses
        // with the model's manifold difference (`model::integrate::free_body_difference`).
        ("plant", &["model"][..]),
        ("sim", &["model", "plant"][..]),
        ("control", &["model", "plant"][..]),
        ("reference", &["model"][..]),
        ("config", &[][..]),
        ("endpoint", &["plant", "log", "model"][..]),
        (
            "task",
            &[
                "config",
                "model",
                "sim",
                "plant",
                "log",
                "control",
                "endpoint",
                "reference",
            ][..],
        ),
        (
            "sweep",
            &[
                "config",
                "task",
                "model",
                "log",
                "reference",
                "control",
                "sim",
                "plant",
            ][..],
        ),
        (
            "cli",
            &[
                "sweep",
                "config",
                "model",
                "sim",
                "plant",
                "log",
                "control",
                "task",
                "endpoint",
                "reference",
            ][..],
        ),
    ])
}

fn walk(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            walk(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn no_module_imports_a_higher_layer() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    walk(&src, &mut files);
    let table = allowed();
    let mut bad = Vec::new();
    for f in files {
        let rel = f.strip_prefix(&src).unwrap();
        let top = rel
            .components()
            .next()
            .unwrap()
            .as_os_str()
            .to_string_lossy()
            .to_string();
        let top = top.trim_end_matches(".rs").to_string();
        if top == "lib" || top == "main" {
            continue;
        }
        let Some(ok) = table.get(top.as_str()) else {
            bad.push(format!(
                "{}: module `{top}` is not in the layering table",
                rel.display()
            ));
            continue;
        };
        let text = std::fs::read_to_string(&f).unwrap();
        for (n, line) in text.lines().enumerate() {
            let mut rest = line;
            while let Some(i) = rest.find("crate::") {
                let after = &rest[i + 7..];
                let name: String = after
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                if name != top && !ok.contains(&name.as_str()) && table.contains_key(name.as_str())
                {
                    bad.push(format!(
                        "{}:{}: `{top}` uses `crate::{name}`",
                        rel.display(),
                        n + 1
                    ));
                }
                rest = &after[name.len()..];
            }
        }
    }
    assert!(bad.is_empty(), "forbidden imports:\n{}", bad.join("\n"));
}
