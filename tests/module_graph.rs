//! The crate's modules depend on one another one way: no two sibling modules (the top-level
//! ones, or the files of one directory module) reach each other, directly or round a longer
//! cycle. A dependency is a path in code (`crate::a::...`, `super::a`, `use super::{a, ...}`)
//! outside comments and unit tests (a file `tests.rs`, or what follows a file's
//! `#[cfg(test)]`); a module reaching its own parent (`super::Item`, a re-export) is not an
//! edge between siblings. The law's own rule (no Rapier type in `src/law/`) is CI's grep.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// Every `.rs` file under `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out.sort();
    out
}

/// A file's module path: `src/press/build.rs` is `["press", "build"]`, `src/press/mod.rs`
/// `["press"]`, `src/lib.rs` `[]`.
fn module_of(src: &Path, file: &Path) -> Vec<String> {
    let rel = file.strip_prefix(src).unwrap();
    let mut parts: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().trim_end_matches(".rs").to_string())
        .collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib")) {
        parts.pop();
    }
    parts
}

/// The code of a file: comments and unit tests left out.
fn code(text: &str, file: &Path) -> String {
    if file.ends_with("tests.rs") {
        return String::new();
    }
    let mut out = String::new();
    for line in text.lines() {
        if line.starts_with("#[cfg(test)]") {
            break;
        }
        let line = line.split("//").next().unwrap_or("");
        out.push_str(line);
        out.push('\n');
    }
    out
}

/// The first path segments a piece of code names after `prefix` (`crate::`, `super::`),
/// braces included: `super::{a::X, b}` names `a` and `b`.
fn named_after(code: &str, prefix: &str) -> Vec<String> {
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect()
    };
    let mut out = Vec::new();
    for part in code.split(prefix).skip(1) {
        if let Some(inner) = part.strip_prefix('{') {
            // The items of one brace, split at the top level only.
            let (mut depth, mut item) = (0, String::new());
            for c in inner.chars() {
                match c {
                    '{' => depth += 1,
                    '}' if depth == 0 => break,
                    '}' => depth -= 1,
                    ',' if depth == 0 => {
                        out.push(ident(item.trim()));
                        item.clear();
                        continue;
                    }
                    _ => {}
                }
                item.push(c);
            }
            out.push(ident(item.trim()));
        } else {
            out.push(ident(part));
        }
    }
    out.retain(|s| !s.is_empty());
    out
}

#[test]
fn no_two_modules_depend_on_each_other() {
    let src = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("src");
    let files = rust_files(&src);
    let modules: BTreeSet<Vec<String>> = files.iter().map(|f| module_of(&src, f)).collect();
    // Sibling edges, by parent module: parent -> (from, to) -> a file that makes it.
    let mut edges: BTreeMap<Vec<String>, BTreeMap<(String, String), String>> = BTreeMap::new();
    for file in &files {
        let here = module_of(&src, file);
        let text = code(&fs::read_to_string(file).unwrap(), file);
        let mut targets: Vec<Vec<String>> = named_after(&text, "crate::")
            .into_iter()
            .map(|first| vec![first])
            .collect();
        if let Some((_, parent)) = here.split_last() {
            for first in named_after(&text, "super::") {
                let mut t = parent.to_vec();
                t.push(first);
                targets.push(t);
            }
        }
        for mut target in targets {
            // The module a path reaches: its longest prefix that is a module.
            while !target.is_empty() && !modules.contains(&target) {
                target.pop();
            }
            let common = here.iter().zip(&target).take_while(|(a, b)| a == b).count();
            if common == here.len() || common == target.len() {
                continue; // the module itself, a child, or an ancestor
            }
            let rel = file.strip_prefix(&src).unwrap().display().to_string();
            edges
                .entry(here[..common].to_vec())
                .or_default()
                .entry((here[common].clone(), target[common].clone()))
                .or_insert(rel);
        }
    }
    assert!(
        edges.get(&Vec::new()).is_some_and(|e| e.len() > 5),
        "the top-level graph was read: {edges:?}"
    );
    let mut cycles = Vec::new();
    for (parent, e) in &edges {
        let nodes: BTreeSet<&String> = e.keys().flat_map(|(a, b)| [a, b]).collect();
        for &start in &nodes {
            // Depth-first from `start`: a path back to it is a cycle.
            let mut stack = vec![(start, vec![start])];
            let mut seen = BTreeSet::new();
            while let Some((at, path)) = stack.pop() {
                for ((a, b), file) in e {
                    if a != at {
                        continue;
                    }
                    if b == start {
                        let names: Vec<&str> = path.iter().map(|s| s.as_str()).collect();
                        cycles.push(format!(
                            "in {}: {} -> {start} (the last edge in {file})",
                            if parent.is_empty() {
                                "crate".into()
                            } else {
                                parent.join("::")
                            },
                            names.join(" -> ")
                        ));
                    } else if seen.insert(b) {
                        let mut p = path.clone();
                        p.push(b);
                        stack.push((b, p));
                    }
                }
            }
        }
    }
    assert!(cycles.is_empty(), "module cycles:\n{}", cycles.join("\n"));
}
