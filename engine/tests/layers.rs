//! The engine's modules in layers: each top-level module may use modules of
//! its own layer or below, never one above, and no two modules may import
//! each other (directly or round a loop). The table is the one in
//! ARCHITECTURE.md; a new module must be placed in it. The check reads the
//! sources as text, so it sees `use crate::x` and inline `crate::x::y` paths
//! alike.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// Layer of each top-level module of engine/src, lowest first.
const LAYERS: &[(&str, u32)] = &[
    ("error", 0),
    ("serde_nan", 0),
    ("locate", 0),
    ("yaml", 0),
    ("kinematics", 0),
    ("limits", 0),
    ("stats", 0),
    ("params", 1),
    ("offsets", 1),
    ("plan", 2),
    ("record", 3),
    ("cell", 4),
    ("fit", 4),
    ("geometry", 4),
    ("design", 5),
    ("interpreter", 6),
    ("resume", 6),
];

/// The top-level modules a source text names through `crate::`.
fn uses(text: &str) -> BTreeSet<String> {
    let code: String = text
        .lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n");
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = BTreeSet::new();
    let mut rest = code.as_str();
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().last();
        rest = &rest[i + "crate::".len()..];
        // `planrun_crate::` or `$crate::` are not this crate's paths.
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_' || c == '$') {
            continue;
        }
        if let Some(group) = rest.strip_prefix('{') {
            // `use crate::{a::X, b}`: the first name of each item at depth 0.
            let (mut depth, mut start) = (0usize, true);
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => start = true,
                    c if start && !c.is_whitespace() => {
                        out.insert(ident(&group[k..]));
                        start = false;
                    }
                    _ => {}
                }
            }
        } else {
            out.insert(ident(rest));
        }
    }
    out.remove("");
    out
}

/// Every rule the modules break: an unplaced module, a use of a higher
/// layer, a cycle. `files` are (top-level module, source text).
fn violations(files: &[(String, String)]) -> Vec<String> {
    let layer: BTreeMap<&str, u32> = LAYERS.iter().cloned().collect();
    let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    let mut bad = Vec::new();
    for (module, text) in files {
        let Some(own) = layer.get(module.as_str()) else {
            bad.push(format!(
                "module `{module}` has no layer: add it to LAYERS and ARCHITECTURE.md"
            ));
            continue;
        };
        for used in uses(text) {
            if used == *module {
                continue;
            }
            match layer.get(used.as_str()) {
                // Crate-root items (`crate::Error`) and macros are not modules.
                None => continue,
                Some(l) if l > own => bad.push(format!(
                    "`{module}` (layer {own}) uses `{used}` (layer {l}), a higher layer"
                )),
                Some(_) => {}
            }
            edges.entry(module.clone()).or_default().insert(used);
        }
    }
    // A cycle through the use graph (only possible within one layer once the
    // rule above holds, but checked over all of it).
    let mut state: BTreeMap<&str, u8> = BTreeMap::new();
    fn visit<'a>(
        m: &'a str,
        edges: &'a BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<&'a str, u8>,
        path: &mut Vec<&'a str>,
        bad: &mut Vec<String>,
    ) {
        match state.get(m) {
            Some(2) => return,
            Some(1) => {
                let from = path.iter().position(|p| *p == m).unwrap_or(0);
                let mut ring: Vec<&str> = path[from..].to_vec();
                ring.push(m);
                bad.push(format!("import cycle: {}", ring.join(" → ")));
                return;
            }
            _ => {}
        }
        state.insert(m, 1);
        path.push(m);
        for n in edges.get(m).into_iter().flatten() {
            visit(n, edges, state, path, bad);
        }
        path.pop();
        state.insert(m, 2);
    }
    for m in edges.keys() {
        visit(m, &edges, &mut state, &mut Vec::new(), &mut bad);
    }
    bad
}

/// (top-level module, text) of every source file under `dir`.
fn sources(root: &Path, dir: &Path, out: &mut Vec<(String, String)>) {
    for entry in std::fs::read_dir(dir).expect("engine/src is readable") {
        let path = entry.expect("a directory entry").path();
        if path.is_dir() {
            sources(root, &path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(root).expect("under engine/src");
            let first = rel
                .components()
                .next()
                .expect("a file name")
                .as_os_str()
                .to_string_lossy();
            let module = first.trim_end_matches(".rs").to_string();
            if module == "lib" {
                continue;
            }
            let text = std::fs::read_to_string(&path).expect("a readable source file");
            out.push((module, text));
        }
    }
}

#[test]
fn engine_modules_use_only_their_layer_and_below_without_cycles() {
    let root = Path::new("src");
    let mut files = Vec::new();
    sources(root, root, &mut files);
    assert!(files.len() > 20, "read engine/src: {} files", files.len());
    let bad = violations(&files);
    assert!(bad.is_empty(), "layer violations:\n{}", bad.join("\n"));
}

#[test]
fn the_check_sees_upward_uses_grouped_and_inline_paths_and_cycles() {
    let f = |m: &str, t: &str| (m.to_string(), t.to_string());
    let files = vec![
        f("plan", "use crate::{error::Error, design::Schedule};"),
        f("params", "fn x() { crate::offsets::correction(&[], 1.0); }"),
        f(
            "offsets",
            "use crate::params::ParamFile; // crate::design in a comment",
        ),
        f("record", "use crate::limits::Timing;"),
        f("newmod", ""),
    ];
    let bad = violations(&files);
    assert!(
        bad.iter()
            .any(|b| b.starts_with("`plan` (layer 2) uses `design`")),
        "{bad:?}"
    );
    assert!(
        bad.iter().any(|b| b.starts_with("import cycle:")
            && b.contains("offsets")
            && b.contains("params")),
        "{bad:?}"
    );
    assert!(
        bad.iter().any(|b| b.contains("`newmod` has no layer")),
        "{bad:?}"
    );
    assert!(!bad.iter().any(|b| b.contains("`record`")), "{bad:?}");
    assert_eq!(bad.len(), 3, "{bad:?}");
}
