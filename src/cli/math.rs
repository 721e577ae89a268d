//! Book staging: resolve `{{#include}}`s and turn LaTeX math into MathML, so
//! the built book renders equations offline, natively in the browser.

use std::path::Path;

use anyhow::Context;
use pulldown_latex::config::DisplayMode;
use pulldown_latex::{Parser, RenderConfig, Storage, push_mathml};

/// Renders one LaTeX formula as MathML.
fn mathml(latex: &str, display: bool) -> anyhow::Result<String> {
    let storage = Storage::new();
    let events: Vec<_> = Parser::new(latex, &storage).collect();
    if let Some(Err(e)) = events.iter().find(|e| e.is_err()) {
        anyhow::bail!("LaTeX {latex:?}: {e}");
    }
    let config = RenderConfig {
        display_mode: if display {
            DisplayMode::Block
        } else {
            DisplayMode::Inline
        },
        ..RenderConfig::default()
    };
    let mut out = String::new();
    push_mathml(&mut out, events.into_iter(), config)
        .map_err(|e| anyhow::anyhow!("LaTeX {latex:?}: {e}"))?;
    Ok(out)
}

/// Replaces `$$…$$` (display) and `\(…\)` (inline) outside code by MathML.
fn convert_line(line: &str) -> anyhow::Result<String> {
    let mut out = String::with_capacity(line.len());
    let mut rest = line;
    while !rest.is_empty() {
        // Leave inline code spans alone.
        let next_code = rest.find('`');
        let next_display = rest.find("$$");
        let next_inline = rest.find("\\(");
        let first = [next_code, next_display, next_inline]
            .into_iter()
            .flatten()
            .min();
        let Some(at) = first else {
            out.push_str(rest);
            break;
        };
        out.push_str(&rest[..at]);
        rest = &rest[at..];
        if Some(at) == next_code {
            let end = rest[1..].find('`').map_or(rest.len(), |e| e + 2);
            out.push_str(&rest[..end]);
            rest = &rest[end..];
        } else if Some(at) == next_display {
            let end = rest[2..].find("$$").context("unclosed $$")?;
            out.push_str(&mathml(&rest[2..2 + end], true)?);
            rest = &rest[end + 4..];
        } else {
            let end = rest[2..].find("\\)").context("unclosed \\(")?;
            out.push_str(&mathml(&rest[2..2 + end], false)?);
            rest = &rest[end + 4..];
        }
    }
    Ok(out)
}

/// Resolves `{{#include PATH}}` lines relative to `dir`.
fn includes(text: &str, dir: &Path) -> anyhow::Result<String> {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let t = line.trim();
        if let Some(path) = t
            .strip_prefix("{{#include ")
            .and_then(|p| p.strip_suffix("}}"))
        {
            let file = dir.join(path.trim());
            let body = std::fs::read_to_string(&file)
                .with_context(|| format!("{{{{#include}}}} of {}", file.display()))?;
            out.push_str(body.trim_end_matches('\n'));
        } else {
            out.push_str(line);
        }
        out.push('\n');
    }
    Ok(out)
}

/// A chapter ready for mdBook: includes resolved, math as MathML, code
/// blocks untouched.
pub fn stage_chapter(text: &str, dir: &Path) -> anyhow::Result<String> {
    let text = includes(text, dir)?;
    let mut out = String::with_capacity(text.len());
    let mut fenced = false;
    for (i, line) in text.lines().enumerate() {
        if line.trim_start().starts_with("```") {
            fenced = !fenced;
            out.push_str(line);
        } else if fenced {
            out.push_str(line);
        } else {
            out.push_str(&convert_line(line).with_context(|| format!("line {}", i + 1))?);
        }
        out.push('\n');
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every chapter's math converts (display math must sit on one line),
    /// so a bad formula fails `cargo test`, not the book build at the end.
    #[test]
    fn every_chapter_of_the_book_converts() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("book/src");
        let mut chapters = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "md") {
                continue;
            }
            chapters += 1;
            let text = std::fs::read_to_string(&path).unwrap();
            let mut fenced = false;
            for (i, line) in text.lines().enumerate() {
                if line.trim_start().starts_with("```") {
                    fenced = !fenced;
                } else if !fenced {
                    convert_line(line)
                        .unwrap_or_else(|e| panic!("{}:{}: {e:#}", path.display(), i + 1));
                }
            }
        }
        assert!(chapters > 10, "read {chapters} chapters");
    }

    #[test]
    fn math_outside_code_becomes_mathml() {
        let s = stage_chapter(
            "a \\(x^2\\) b `\\(no\\)`\n$$E = \\sqrt{y}$$\n```\n$$kept$$\n```\n",
            Path::new("."),
        )
        .unwrap();
        assert!(s.contains("<math") && s.contains("<msup>"), "{s}");
        assert!(s.contains("`\\(no\\)`"));
        assert!(s.contains("$$kept$$"));
        assert!(s.contains("display=\"block\""), "{s}");
        assert!(stage_chapter("$$x", Path::new(".")).is_err());
    }
}
