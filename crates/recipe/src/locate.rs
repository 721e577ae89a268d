//! Parse errors that name the field and its line.
//!
//! A component (`[plant]`, `[parameterisation]`, …) is a typetag object, and
//! typetag reads its table as a whole before its type's own fields, so the
//! TOML parser's error points at the table's header: `invalid type: string
//! "ten", expected usize` with no field. This finds the field (by reading
//! the recipe again without each of the table's keys in turn: the key whose
//! absence changes the error is the one at fault, looking into its
//! sub-tables in turn) and its line.

use serde::de::DeserializeOwned;

/// The dotted path of the table whose header `line` is, e.g.
/// `[objective.inner]` → `objective.inner`.
fn header_path(line: &str) -> Option<String> {
    let t = line.trim();
    let inner = t.strip_prefix("[[").and_then(|r| r.split("]]").next());
    let inner = inner.or_else(|| t.strip_prefix('[').and_then(|r| r.split(']').next()))?;
    Some(inner.trim().to_string())
}

/// The 1-based line of `key = …` inside the table that starts at line
/// `header` (0-based), if the table writes it on a line of its own.
fn key_line(text: &str, header: usize, key: &str) -> Option<usize> {
    for (i, line) in text.lines().enumerate().skip(header + 1) {
        let t = line.trim_start();
        if t.starts_with('[') {
            return None;
        }
        if let Some(rest) = t.strip_prefix(key)
            && rest.trim_start().starts_with('=')
        {
            return Some(i + 1);
        }
    }
    None
}

/// `err` (from reading `text` as a `T`), with the field and line named when
/// the parser pointed at a table's header; else its own message.
pub(crate) fn describe<T: DeserializeOwned>(text: &str, err: &toml::de::Error) -> String {
    let fallback = err.to_string().trim_end().to_string();
    let Some(span) = err.span() else {
        return fallback;
    };
    let header = text[..span.start.min(text.len())].matches('\n').count();
    let Some(path) = text.lines().nth(header).and_then(header_path) else {
        return fallback;
    };
    let message = err.message().trim_end();
    // `unknown field `x``: the parser names the key; find its line.
    let named = message
        .strip_prefix("unknown field `")
        .and_then(|r| r.split('`').next())
        .map(str::to_string);
    let key = named.or_else(|| culprit::<T>(text, &path, message));
    let Some(key) = key else {
        return fallback;
    };
    if let Some(line) = key_line(text, header, &key) {
        return format!("line {line}: {path}.{key}: {message}");
    }
    // A key of a sub-table (`rig.clock`): its line under that table's header.
    if let Some((sub, leaf)) = key.rsplit_once('.') {
        let table = format!("{path}.{sub}");
        let sub_header = text
            .lines()
            .position(|l| header_path(l).as_deref() == Some(table.as_str()));
        if let Some(line) = sub_header.and_then(|h| key_line(text, h, leaf)) {
            return format!("line {line}: {table}.{leaf}: {message}");
        }
    }
    // The key may sit in a sub-table of this one (`[[study.parameters]]`
    // under `[study]`): the first such line below the header, with its
    // table's path (and element, for an array of tables).
    if let Some((line, sub)) = sub_table_key(text, header, &path, &key) {
        return format!("line {line}: {sub}.{key}: {message}");
    }
    format!("line {}: {path}.{key}: {message}", header + 1)
}

/// The 1-based line of `key = …` in a sub-table of `path` below line
/// `header`, and that sub-table's path (`study.parameters[1]`).
fn sub_table_key(text: &str, header: usize, path: &str, key: &str) -> Option<(usize, String)> {
    let mut current: Option<String> = None;
    let mut seen: std::collections::HashMap<String, usize> = Default::default();
    for (i, line) in text.lines().enumerate().skip(header + 1) {
        let t = line.trim_start();
        if t.starts_with('[') {
            let p = header_path(t)?;
            if !(p.starts_with(path) && p[path.len()..].starts_with('.')) {
                return None;
            }
            current = Some(if t.starts_with("[[") {
                let n = seen.entry(p.clone()).or_insert(0);
                *n += 1;
                format!("{p}[{}]", *n - 1)
            } else {
                p
            });
            continue;
        }
        if let (Some(sub), Some(rest)) = (&current, t.strip_prefix(key))
            && rest.trim_start().starts_with('=')
        {
            return Some((i + 1, sub.clone()));
        }
    }
    None
}

/// The key of table `path` whose removal changes the error `message`.
fn culprit<T: DeserializeOwned>(text: &str, path: &str, message: &str) -> Option<String> {
    let doc: toml::Table = toml::from_str(text).ok()?;
    let parts: Vec<&str> = path.split('.').collect();
    let table = parts.iter().try_fold(&doc, |t, p| t.get(*p)?.as_table())?;
    for key in table.keys().filter(|k| *k != "type") {
        let mut probe = doc.clone();
        let t = parts
            .iter()
            .try_fold(&mut probe, |t, p| t.get_mut(*p)?.as_table_mut())?;
        t.remove(key);
        let same = match toml::to_string(&probe)
            .ok()
            .map(|s| toml::from_str::<T>(&s))
        {
            Some(Err(e)) => e.message().trim_end() == message,
            _ => false,
        };
        if !same {
            // A sub-table (`[study.rig]` under `[study]`): the key inside it.
            if table[key].is_table()
                && let Some(inner) = culprit::<T>(text, &format!("{path}.{key}"), message)
            {
                return Some(format!("{key}.{inner}"));
            }
            return Some(key.clone());
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn headers_name_their_tables() {
        assert_eq!(
            header_path("[objective.inner]").as_deref(),
            Some("objective.inner")
        );
        assert_eq!(
            header_path("[[study.parameters]] # x").as_deref(),
            Some("study.parameters")
        );
        assert_eq!(header_path("segments = 3"), None);
    }

    #[test]
    fn keys_in_arrays_of_sub_tables_name_their_element() {
        let text = "[study]\ntype = \"grid\"\n[[study.parameters]]\nname = \"a\"\n[[study.parameters]]\nvalus = 1\n[other]\nvalus = 2\n";
        assert_eq!(
            sub_table_key(text, 0, "study", "valus"),
            Some((6, "study.parameters[1]".to_string()))
        );
        assert_eq!(sub_table_key(text, 0, "study", "nothing"), None);
    }

    #[test]
    fn keys_are_found_inside_their_table_only() {
        let text = "[a]\nx = 1\n[b]\ny = 2\n";
        assert_eq!(key_line(text, 0, "x"), Some(2));
        assert_eq!(key_line(text, 0, "y"), None);
        assert_eq!(key_line(text, 2, "y"), Some(4));
    }
}
