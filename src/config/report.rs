//! Text rendering of config problems: the `file:line:col: message (expected)` line followed by
//! the offending source line with the span underlined, rustc style. Formatting only; the CLI
//! decides where it is printed.

use super::error::{ConfigError, ConfigErrors};

/// Renders one problem; `source` is the file's text (no snippet without it or without a span).
pub fn render(error: &ConfigError, source: Option<&str>) -> String {
    let mut out = error.to_string();
    out.push('\n');
    let (Some(text), Some(span)) = (source, &error.span) else {
        return out;
    };
    if error.line == 0 || span.start > text.len() {
        return out;
    }
    let mut start = span.start;
    while !text.is_char_boundary(start) {
        start -= 1;
    }
    let line_start = text[..start].rfind('\n').map_or(0, |i| i + 1);
    let line_end = text[start..].find('\n').map_or(text.len(), |i| start + i);
    let line = text[line_start..line_end].trim_end_matches('\r');
    let mut end = span.end.clamp(start, line_start + line.len());
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    let number = error.line.to_string();
    let gutter = " ".repeat(number.len());
    // Keep tabs in the lead-in so the carets line up under the span.
    let lead: String = text[line_start..start]
        .chars()
        .map(|c| if c == '\t' { '\t' } else { ' ' })
        .collect();
    let carets = "^".repeat(text[start..end].chars().count().max(1));
    out.push_str(&format!(
        "{gutter} |\n{number} | {line}\n{gutter} | {lead}{carets}\n"
    ));
    out
}

/// Renders every problem in `errors`, separated by blank lines.
pub fn render_all(errors: &ConfigErrors) -> String {
    errors
        .errors
        .iter()
        .map(|e| render(e, errors.sources.get(&e.file).map(|s| &**s)))
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    #[test]
    fn underlines_the_span_under_the_line() {
        let text = "name = \"x\"\n\tgear_ratio = -25\n";
        let start = text.find("-25").expect("present");
        let e = ConfigError {
            file: PathBuf::from("r.toml"),
            line: 2,
            col: 15,
            span: Some(start..start + 3),
            message: "gear_ratio = -25 is not positive".into(),
            expected: Some("expected gear_ratio > 0".into()),
        };
        let r = render(&e, Some(text));
        assert_eq!(
            r,
            "r.toml:2:15: gear_ratio = -25 is not positive (expected gear_ratio > 0)\n  |\n2 | \tgear_ratio = -25\n  | \t             ^^^\n"
        );
    }

    #[test]
    fn no_snippet_without_span() {
        let e = ConfigError::whole_file("x.toml", "file not found");
        assert_eq!(render(&e, Some("abc")), "x.toml: file not found\n");
    }
}
