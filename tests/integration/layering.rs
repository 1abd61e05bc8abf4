//! The library's layers and their one allowed direction of imports (`src/lib.rs`): every
//! `crate::` path in `src/` (the binary's `main.rs` and `cli/` aside) is read, and a path
//! from one top-level module into another must go down the list below. A new top-level
//! module must be placed in the list; a cycle between top-level modules is reported on its
//! own, naming the imports that make it.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

/// The library's layers, bottom first: a module may import only modules listed before it.
const LAYERS: &[&str] =
    &["base", "vision", "kinematics", "estimation", "layer", "io", "config", "recording", "synth", "quality", "report"];

/// One `crate::` path in a file: where it is and which top-level module it names.
#[derive(Clone, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Import {
    /// File, relative to the crate root.
    file: String,
    /// 1-based line.
    line: usize,
    /// The importing file's top-level module.
    from: String,
    /// The imported top-level module.
    to: String,
}

/// The top-level module a source file belongs to (`src/vision/canny.rs` → `vision`), or
/// `None` for the crate root and the binary's files.
fn top_module(file: &str) -> Option<String> {
    let rest = file.strip_prefix("src/")?;
    let first = rest.split('/').next()?;
    let name = first.strip_suffix(".rs").unwrap_or(first);
    (!matches!(name, "lib" | "main" | "cli")).then(|| name.to_string())
}

/// The text of a line without its `//` comment (doc comments included: an intra-doc link is
/// no import).
fn code_of(line: &str) -> &str {
    line.find("//").map_or(line, |i| &line[..i])
}

/// The top-level modules named by `crate::` paths in `code`: `crate::a::b` names `a`, and
/// `crate::{a::x, b}` names `a` and `b`.
fn named_modules(code: &str) -> Vec<String> {
    let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("crate::") {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue; // `beadscope_crate::` or the like, not our crate
        }
        if let Some(group) = rest.strip_prefix('{') {
            // A group: the first segment of each comma-separated item at depth 0.
            let mut depth = 0;
            let mut item_start = true;
            for (k, c) in group.char_indices() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => item_start = true,
                    c if item_start && !c.is_whitespace() => {
                        item_start = false;
                        let name = ident(&group[k..]);
                        if !name.is_empty() {
                            out.push(name);
                        }
                    }
                    _ => {}
                }
            }
        } else {
            let name = ident(rest);
            if !name.is_empty() {
                out.push(name);
            }
        }
    }
    out
}

/// Every import between different top-level modules in `files` (path relative to the crate
/// root, and text). A group `use crate::{…}` spread over several lines is read as one.
fn imports(files: &BTreeMap<String, String>) -> Vec<Import> {
    let mut out = Vec::new();
    for (file, text) in files {
        let Some(from) = top_module(file) else { continue };
        let lines: Vec<&str> = text.lines().map(code_of).collect();
        let mut k = 0;
        while k < lines.len() {
            let mut code = lines[k].to_string();
            let start = k;
            // Join a multi-line group until its braces balance.
            if code.contains("crate::{") {
                let depth = |s: &str| s.matches('{').count() as i64 - s.matches('}').count() as i64;
                while depth(&code) > 0 && k + 1 < lines.len() {
                    k += 1;
                    code.push(' ');
                    code.push_str(lines[k]);
                }
            }
            for to in named_modules(&code) {
                if to != from {
                    out.push(Import { file: file.clone(), line: start + 1, from: from.clone(), to });
                }
            }
            k += 1;
        }
    }
    out
}

/// What breaks the layering: imports of a layer at or above the importer's, modules missing
/// from `layers`, and cycles between top-level modules. Empty when all is well.
fn violations(files: &BTreeMap<String, String>, layers: &[&str]) -> Vec<String> {
    let rank = |m: &str| layers.iter().position(|l| *l == m);
    let imports = imports(files);
    let mut out = Vec::new();
    let modules: BTreeSet<String> = files.keys().filter_map(|f| top_module(f)).collect();
    for m in &modules {
        if rank(m).is_none() {
            out.push(format!("top-level module `{m}` is not in the list of layers: place it"));
        }
    }
    for i in &imports {
        if let (Some(from), Some(to)) = (rank(&i.from), rank(&i.to)) {
            if to > from {
                out.push(format!(
                    "{}:{}: `{}` imports `crate::{}`, a layer above its own (allowed: {})",
                    i.file,
                    i.line,
                    i.from,
                    i.to,
                    if from == 0 { "none".to_string() } else { layers[..from].join(", ") }
                ));
            }
        }
    }
    out.extend(cycles(&imports));
    out
}

/// Cycles in the graph of top-level modules, each named once with one import per arrow.
fn cycles(imports: &[Import]) -> Vec<String> {
    let mut edges: BTreeMap<&str, BTreeMap<&str, &Import>> = BTreeMap::new();
    for i in imports {
        edges.entry(i.from.as_str()).or_default().entry(i.to.as_str()).or_insert(i);
    }
    let mut found = BTreeSet::new();
    let mut out = Vec::new();
    for &start in edges.keys() {
        // Depth-first search for a path back to `start`.
        let mut stack = vec![(start, vec![start])];
        let mut seen = BTreeSet::new();
        while let Some((node, path)) = stack.pop() {
            for &next in edges.get(node).into_iter().flat_map(|m| m.keys()) {
                if next == start {
                    let mut cycle: Vec<&str> = path.clone();
                    // One name per cycle: rotated to start at its smallest module.
                    let min = cycle.iter().enumerate().min_by_key(|(_, m)| **m).map_or(0, |(k, _)| k);
                    cycle.rotate_left(min);
                    if found.insert(cycle.clone()) {
                        let via: Vec<String> = path
                            .iter()
                            .zip(path.iter().skip(1).chain(std::iter::once(&start)))
                            .map(|(a, b)| {
                                let i = edges[a][b];
                                format!("{}:{} ({a} → {b})", i.file, i.line)
                            })
                            .collect();
                        out.push(format!("import cycle {} → {}: {}", cycle.join(" → "), cycle[0], via.join(", ")));
                    }
                } else if seen.insert(next) {
                    let mut p = path.clone();
                    p.push(next);
                    stack.push((next, p));
                }
            }
        }
    }
    out
}

/// Every `.rs` file under `dir`, keyed by its path relative to `root`.
fn read_tree(root: &Path, dir: &Path, files: &mut BTreeMap<String, String>) {
    let entries = std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    for entry in entries {
        let path = entry.expect("directory entry").path();
        if path.is_dir() {
            read_tree(root, &path, files);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let rel = path.strip_prefix(root).expect("under the root").to_string_lossy().replace('\\', "/");
            let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            files.insert(rel, text);
        }
    }
}

#[test]
fn the_library_imports_only_downwards_and_has_no_cycle() {
    let root = crate::util::root();
    let mut files = BTreeMap::new();
    read_tree(&root, &root.join("src"), &mut files);
    assert!(files.len() > 40, "read {} files", files.len());
    // The list is the library's: every top-level module of src/ is in it.
    let modules: BTreeSet<String> = files.keys().filter_map(|f| top_module(f)).collect();
    assert_eq!(modules, LAYERS.iter().map(|s| s.to_string()).collect(), "LAYERS and src/ disagree");
    let bad = violations(&files, LAYERS);
    assert!(bad.is_empty(), "the layering is broken:\n{}", bad.join("\n"));
}

fn tree(files: &[(&str, &str)]) -> BTreeMap<String, String> {
    files.iter().map(|(p, t)| (p.to_string(), t.to_string())).collect()
}

#[test]
fn the_checker_names_an_upward_import_and_a_cycle() {
    let layers = ["low", "mid", "high"];
    // A clean tree: imports go down, in every form the crate uses.
    let clean = tree(&[
        ("src/lib.rs", "pub mod low;\npub mod mid;\npub mod high;\nuse crate::high::X;"),
        ("src/low.rs", "//! See [`crate::high::Thing`] (a doc link is no import).\nuse std::fmt;"),
        ("src/mid/mod.rs", "use crate::low::a;\nfn f() { crate::low::b(); }"),
        ("src/high/x.rs", "use crate::{\n    low::a,\n    mid::{b, c},\n};\nuse super::y;"),
        ("src/main.rs", "use beadscope::high::X;"),
        ("src/cli/mod.rs", "use crate::anything;"),
    ]);
    assert_eq!(violations(&clean, &layers), Vec::<String>::new());

    // One deliberate upward import, inside a multi-line group.
    let mut upward = clean.clone();
    upward.insert("src/mid/z.rs".into(), "fn g() {}\nuse crate::{\n    low::a,\n    high::H,\n};".into());
    // `high` imports `mid` already, so the upward import also closes a cycle.
    let bad = violations(&upward, &layers);
    assert_eq!(bad.len(), 2, "{bad:?}");
    assert!(bad[0].starts_with("src/mid/z.rs:2: `mid` imports `crate::high`, a layer above its own"), "{}", bad[0]);
    assert!(bad[1].starts_with("import cycle high → mid → high: src/high/x.rs:1"), "{}", bad[1]);

    // A cycle low → mid → low: the upward import and the cycle, each named.
    let mut cycle = clean.clone();
    cycle.insert("src/low.rs".into(), "fn h() { let _ = crate::mid::m(); }".into());
    let bad = violations(&cycle, &layers);
    assert!(bad.iter().any(|v| v.starts_with("src/low.rs:1: `low` imports `crate::mid`")), "{bad:?}");
    assert!(bad.iter().any(|v| v.starts_with("import cycle low → mid → low")), "{bad:?}");

    // A module missing from the list is named.
    let mut stray = clean;
    stray.insert("src/extra.rs".into(), String::new());
    assert_eq!(violations(&stray, &layers), vec!["top-level module `extra` is not in the list of layers: place it"]);
}
