//! The docs match the code: every `cargo run --example NAME -- FLAGS` that the README, docs/
//! and the examples' own docs show names an example that exists and flags it accepts, and
//! every repository file they name (a path in backticks, a command's argument, a Markdown
//! link, with its `#anchor`) exists.
//!
//! The flags an example accepts are read from its clap definition: each `#[arg(long ...)]`
//! field `foo_bar` is `--foo-bar` (or the `long = "..."` it names), plus clap's `--help` and
//! `--version`. Paths under `out/` are outputs; placeholders (`FILE`, `DIR`, `N`, `<...>`) are
//! skipped.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// The repository root.
fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Every file under `dir` (relative to the root) whose name ends with `ext`.
fn files(dir: &str, ext: &str) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![root().join(dir)];
    while let Some(d) = stack.pop() {
        let Ok(entries) = fs::read_dir(&d) else {
            continue;
        };
        for e in entries.flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else if p.to_string_lossy().ends_with(ext) {
                out.push(p);
            }
        }
    }
    out.sort();
    out
}

/// The documents to check: the README and docs/*.md whole, and the doc comments (`//!`,
/// `///`) of every example, source and test file.
fn documents() -> Vec<(PathBuf, String)> {
    let mut docs: Vec<(PathBuf, String)> = std::iter::once(root().join("README.md"))
        .chain(files("docs", ".md"))
        .map(|p| {
            let text = fs::read_to_string(&p).unwrap();
            (p, text)
        })
        .collect();
    for dir in ["examples", "src", "tests", "benches"] {
        for p in files(dir, ".rs") {
            if p.ends_with("docs_match.rs") {
                continue;
            }
            let text: String = fs::read_to_string(&p)
                .unwrap()
                .lines()
                .map(str::trim_start)
                .filter(|l| l.starts_with("//!") || l.starts_with("///"))
                .map(|l| format!("{}\n", &l[3..]))
                .collect();
            docs.push((p, text));
        }
    }
    docs
}

/// The flags each example accepts, from its clap `#[arg(long ...)]` fields.
fn example_flags() -> BTreeMap<String, BTreeSet<String>> {
    let mut out = BTreeMap::new();
    for entry in fs::read_dir(root().join("examples")).unwrap().flatten() {
        let p = entry.path();
        let (name, sources) = if p.is_dir() {
            if !p.join("main.rs").exists() {
                continue;
            }
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (
                name,
                files(
                    &format!("examples/{}", p.file_name().unwrap().to_string_lossy()),
                    ".rs",
                ),
            )
        } else if p.extension().is_some_and(|e| e == "rs") {
            (
                p.file_stem().unwrap().to_string_lossy().into_owned(),
                vec![p.clone()],
            )
        } else {
            continue;
        };
        let mut flags: BTreeSet<String> = ["--help", "--version"].map(String::from).into();
        for source in sources {
            let text = fs::read_to_string(source).unwrap();
            // An attribute may span lines: gather `#[arg(` up to its `)]`.
            let mut attribute: Option<String> = None;
            let mut pending: Option<Option<String>> = None;
            for line in text.lines().map(str::trim) {
                if let Some(a) = &mut attribute {
                    a.push(' ');
                    a.push_str(line);
                } else if line.starts_with("#[arg(") {
                    attribute = Some(line.to_string());
                } else if let Some(named) = &pending {
                    if line.starts_with("#[") || line.starts_with("///") || line.is_empty() {
                        continue;
                    }
                    let field = line.trim_start_matches("pub ").split(':').next().unwrap();
                    let flag = named.clone().unwrap_or_else(|| field.replace('_', "-"));
                    flags.insert(format!("--{flag}"));
                    pending = None;
                    continue;
                } else {
                    continue;
                }
                let a = attribute.as_deref().unwrap();
                if !a.ends_with(")]") {
                    continue;
                }
                let long = a
                    .split(|c: char| !(c.is_alphanumeric() || c == '_'))
                    .any(|w| w == "long");
                if long {
                    let named = a
                        .split("long = \"")
                        .nth(1)
                        .and_then(|rest| rest.split('"').next())
                        .map(String::from);
                    pending = Some(named);
                }
                attribute = None;
            }
        }
        out.insert(name, flags);
    }
    out
}

/// A token that stands for a value the reader fills in.
fn placeholder(token: &str) -> bool {
    token.contains('<')
        || token.contains("FILE")
        || token.contains("DIR")
        || token.contains("_N")
        || token.contains("my_")
        || token.starts_with("out/")
        || token.starts_with("$")
}

/// The repository paths a piece of text names: tokens that start with a top-level folder of
/// the repository (or are a root file) and hold no placeholder, without a trailing
/// `:line`, `,`, `.` or `)`.
fn named_paths(text: &str) -> Vec<String> {
    const TOP: [&str; 8] = [
        "assets/",
        "docs/",
        "examples/",
        "src/",
        "tests/",
        "benches/",
        "patches/",
        ".ci/",
    ];
    let mut out = Vec::new();
    for raw in text.split(|c: char| c.is_whitespace() || "`'\"()[]{},;*|".contains(c)) {
        let token = raw.trim_end_matches(['.', ':']);
        let token = token.split(':').next().unwrap_or("");
        let token = token.split('#').next().unwrap_or("");
        if !TOP.iter().any(|t| token.starts_with(t)) || placeholder(token) {
            continue;
        }
        // A glob or a pattern (`assets/figures/*.png`, `src/law/`) is a folder check.
        out.push(token.to_string());
    }
    out
}

/// GitHub's anchor of a Markdown heading.
fn anchor(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '-' || c == '_' => Some(c),
            _ => None,
        })
        .collect()
}

fn anchors(file: &Path) -> BTreeSet<String> {
    fs::read_to_string(file)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| anchor(l.trim_start_matches('#')))
        .collect()
}

#[test]
fn every_command_in_the_docs_names_an_example_and_flags_it_has() {
    let flags = example_flags();
    assert!(flags.contains_key("punch_press"), "{:?}", flags.keys());
    let mut wrong = Vec::new();
    for (file, text) in documents() {
        for (n, line) in text.lines().enumerate() {
            let Some(at) = line.find("--example ") else {
                continue;
            };
            let rest = &line[at + "--example ".len()..];
            let rest = rest.split('`').next().unwrap_or(rest);
            let rest = rest.split(" #").next().unwrap_or(rest);
            let mut tokens = rest.split_whitespace();
            let Some(name) = tokens.next() else {
                continue;
            };
            let where_ = format!("{}:{}", file.display(), n + 1);
            let Some(accepted) = flags.get(name) else {
                wrong.push(format!("{where_}: no example `{name}`"));
                continue;
            };
            for token in tokens.skip_while(|t| *t != "--").skip(1) {
                if token.starts_with("--") && !accepted.contains(token) {
                    wrong.push(format!("{where_}: `{name}` has no flag `{token}`"));
                }
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "commands that do not run:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn every_file_the_docs_name_exists() {
    let mut missing = Vec::new();
    for (file, text) in documents() {
        for path in named_paths(&text) {
            let p = path.trim_end_matches('/');
            if p.contains('*') {
                let dir = root().join(&p[..p.rfind('/').unwrap_or(0)]);
                if !dir.is_dir() {
                    missing.push(format!("{}: {path}", file.display()));
                }
            } else if !root().join(p).exists() && !root().join(format!("{p}.rs")).exists() {
                missing.push(format!("{}: {path}", file.display()));
            }
        }
    }
    // Markdown links, relative to the document, and their anchors.
    for file in std::iter::once(root().join("README.md")).chain(files("docs", ".md")) {
        let text = fs::read_to_string(&file).unwrap();
        for part in text.split("](").skip(1) {
            let target = part.split(')').next().unwrap_or("");
            if target.starts_with("http") || target.is_empty() {
                continue;
            }
            let (path, frag) = match target.split_once('#') {
                Some((p, f)) => (p, Some(f)),
                None => (target, None),
            };
            let linked = if path.is_empty() {
                file.clone()
            } else {
                file.parent().unwrap().join(path)
            };
            if !linked.exists() {
                missing.push(format!("{}: link {target}", file.display()));
            } else if let Some(f) = frag
                && linked.extension().is_some_and(|e| e == "md")
                && !anchors(&linked).contains(f)
            {
                missing.push(format!(
                    "{}: link {target} (no such heading)",
                    file.display()
                ));
            }
        }
    }
    assert!(
        missing.is_empty(),
        "named but missing:\n{}",
        missing.join("\n")
    );
}
