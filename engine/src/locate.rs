//! Finds the line and column of a dotted key path in YAML text, so that errors
//! found after parsing (validation) point at the offending key like parse
//! errors do. The YAML parser keeps no positions in its values; this walks the
//! text, matching each key of the path in turn after the previous one, which
//! works for block and flow mappings alike.

/// 1-based (line, column) of the last key of `path` found in `text`.
pub fn locate(text: &str, path: &str) -> Option<(usize, usize)> {
    let mut from = 0usize;
    let mut found = None;
    for key in path.split('.').filter(|k| !k.is_empty()) {
        // List indices ("values[2]") locate their key.
        let key = key.split('[').next().unwrap_or(key);
        match find_key(text, key, from) {
            Some(pos) => {
                found = Some(pos);
                from = pos + key.len();
            }
            None => break,
        }
    }
    found.map(|pos| line_col(text, pos))
}

fn find_key(text: &str, key: &str, from: usize) -> Option<usize> {
    let bytes = text.as_bytes();
    let mut start = from;
    while let Some(rel) = text.get(start..)?.find(key) {
        let pos = start + rel;
        let end = pos + key.len();
        let before_ok = pos == 0
            || matches!(
                bytes[pos - 1],
                b' ' | b'{' | b',' | b'\n' | b'\t' | b'"' | b'\''
            );
        let rest = text[end..].trim_start_matches(['"', '\'']);
        let after_ok = rest.trim_start_matches([' ', '\t']).starts_with(':');
        let in_comment = text[..pos]
            .rsplit('\n')
            .next()
            .is_some_and(|l| l.contains('#'));
        if before_ok && after_ok && !in_comment {
            return Some(pos);
        }
        start = end;
    }
    None
}

fn line_col(text: &str, pos: usize) -> (usize, usize) {
    let before = &text[..pos];
    let line = before.matches('\n').count() + 1;
    let col = pos - before.rfind('\n').map(|i| i + 1).unwrap_or(0) + 1;
    (line, col)
}

/// An issue at key `path` of `text`, located there when the key is found.
pub fn issue_at(text: &str, path: &str, message: impl Into<String>) -> crate::Issue {
    let pos = locate(text, path);
    crate::Issue {
        path: path.to_string(),
        line: pos.map(|p| p.0),
        column: pos.map(|p| p.1),
        message: message.into(),
        suggestion: None,
    }
}

/// The candidate nearest to `word` by edit distance, if it is near enough to be
/// a likely misspelling.
pub fn nearest<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let limit = (word.len() / 3).max(2);
    candidates
        .into_iter()
        .map(|c| (levenshtein(word, c), c))
        .filter(|(d, _)| *d <= limit)
        .min_by_key(|(d, _)| *d)
        .map(|(_, c)| c)
}

fn levenshtein(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut prev: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut cur = vec![i + 1; b.len() + 1];
        for (j, cb) in b.iter().enumerate() {
            let sub = prev[j] + usize::from(ca != *cb);
            cur[j + 1] = sub.min(prev[j + 1] + 1).min(cur[j] + 1);
        }
        prev = cur;
    }
    prev[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLAN: &str = "name: x\ndesign:\n  sweep: {heating_s: {from: 0.0, to: 2.5, step: 0.0}}\n  replicates: 2\n";

    #[test]
    fn finds_flow_and_block_keys() {
        assert_eq!(locate(PLAN, "design.sweep.heating_s.step"), Some((3, 43)));
        assert_eq!(locate(PLAN, "design.replicates"), Some((4, 3)));
        assert_eq!(locate(PLAN, "name"), Some((1, 1)));
    }

    #[test]
    fn suggests_near_keys_only() {
        let keys = ["preheat_s", "heating_s", "beta_deg"];
        assert_eq!(nearest("heatng_s", keys), Some("heating_s"));
        assert_eq!(nearest("temperature", keys), None);
    }
}
