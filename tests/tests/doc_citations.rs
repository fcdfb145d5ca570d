//! Every section citation in the repository resolves to a heading in a file of the repository
//! (docs/extending.md §Design docs): a reader of a clone can follow "docs/backbone.md §3.3 step 7".
//!
//! A citation names its file, or takes the nearest file named before it in the same block: a run
//! of comment lines in code, a paragraph in Markdown (where an unnamed file is the page itself).
//! A numbered section (docs/backbone.md §3.3) needs a heading numbered so (`## 3.3 …`, or a `3.x`
//! subsection for a plain `3`); a named one (docs/robustness.md §Configs) needs a heading whose
//! text begins the words after the section mark. The notes the project was written from are
//! outside the repository, so no file may cite them.

use std::fs;
use std::path::{Path, PathBuf};

/// The repository root.
fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The files whose text may cite: sources, profiles, scripts, docs and the result pages; not
/// build outputs, data or runs.
fn cited_files() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            if p.is_dir() {
                if !["target", "data", "runs", "fixtures", "snapshots"].contains(&name.as_str())
                    && !name.starts_with('.')
                {
                    walk(&p, out);
                }
            } else if [".rs", ".toml", ".md", ".sh", ".py"].iter().any(|x| name.ends_with(x)) {
                out.push(p);
            }
        }
    }
    let mut out = Vec::new();
    walk(&root(), &mut out);
    out.push(root().join(".ci/run"));
    out.retain(|p| p.exists());
    out.sort();
    out
}

/// The text of `file` split into blocks (see the module doc), comment markers removed.
fn blocks(file: &Path, text: &str) -> Vec<String> {
    let markdown = file.extension().is_some_and(|e| e == "md");
    let rust = file.extension().is_some_and(|e| e == "rs");
    let markers: &[&str] = if rust { &["//!", "///", "//"] } else { &["#"] };
    let mut out = Vec::new();
    let mut current = String::new();
    for line in text.lines() {
        let t = line.trim();
        let body = if markdown {
            (!t.is_empty()).then_some(t)
        } else {
            markers.iter().find_map(|m| t.starts_with(m).then(|| t[m.len()..].trim()))
        };
        match body {
            Some(b) => {
                current.push(' ');
                current.push_str(b);
            }
            None if !current.is_empty() => out.push(std::mem::take(&mut current)),
            None => {}
        }
        // A code line may end with a comment.
        if rust
            && body.is_none()
            && let Some(i) = line.find("// ")
        {
            out.push(line[i + 3..].to_owned());
        }
    }
    if !current.is_empty() {
        out.push(current);
    }
    out
}

/// The headings of a Markdown file, `#` marks removed.
fn headings(path: &Path) -> Vec<String> {
    fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter(|l| l.starts_with('#'))
        .map(|l| l.trim_start_matches('#').trim().to_owned())
        .collect()
}

/// Whether `section` (the text after a section mark) names one of `heads`.
fn resolves(section: &str, heads: &[String]) -> bool {
    let number: String = section.chars().take_while(|c| c.is_ascii_digit() || *c == '.').collect();
    let number = number.trim_end_matches('.');
    if !number.is_empty() {
        return heads.iter().any(|h| {
            let n = h.split_whitespace().next().unwrap_or("").trim_end_matches('.');
            n == number || n.starts_with(&format!("{number}."))
        });
    }
    let words = section.split_whitespace().collect::<Vec<_>>().join(" ");
    heads.iter().any(|h| !h.is_empty() && words.starts_with(h.as_str()))
}

/// The last Markdown path named in `text`, e.g. `docs/backbone.md`.
fn last_path(text: &str) -> Option<String> {
    let end = text.rfind(".md")?;
    let start = text[..end]
        .char_indices()
        .rev()
        .find(|(_, c)| !(c.is_ascii_alphanumeric() || "_-./".contains(*c)))
        .map_or(0, |(i, c)| i + c.len_utf8());
    (start < end).then(|| text[start..end + 3].to_owned())
}

#[test]
fn every_section_citation_resolves_to_a_heading_in_the_repository() {
    let root = root();
    let mut bad = Vec::new();
    let mut count = 0;
    for file in cited_files() {
        let text = fs::read_to_string(&file).unwrap();
        let rel = file.strip_prefix(&root).unwrap().display().to_string();
        for block in blocks(&file, &text) {
            for (i, _) in block.match_indices('§') {
                count += 1;
                let section = &block[i + '§'.len_utf8()..];
                let target = match last_path(&block[..i]) {
                    Some(p) => root.join(p),
                    None if rel.ends_with(".md") => file.clone(),
                    None => {
                        bad.push(format!("{rel}: `§{}` names no file", short(section)));
                        continue;
                    }
                };
                if !resolves(section, &headings(&target)) {
                    let t = target.strip_prefix(&root).unwrap_or(&target).display();
                    bad.push(format!("{rel}: `{t} §{}` is not a heading there", short(section)));
                }
            }
        }
    }
    assert!(count > 300, "only {count} citations found: is the walk right?");
    assert!(bad.is_empty(), "{} unresolved citations:\n{}", bad.len(), bad.join("\n"));
}

#[test]
fn no_file_cites_the_notes_outside_the_repository() {
    // A `.md` a line names is a path from the repository root, from `docs/` or from the naming
    // file's folder, or the name of a Markdown file the repository holds or a command writes;
    // any other lies outside the repository (the notes the project was written from among them).
    // `physics.md` must be `docs/physics.md`: a bare one could mean the notes' page of that name.
    let outside = ["../shared", "shared/spec", "shared/paper"];
    let written = ["report.md", "gemm-shapes.md"];
    let files = cited_files();
    let held: Vec<String> =
        files.iter().map(|f| f.file_name().unwrap().to_string_lossy().into_owned()).collect();
    let mut bad = Vec::new();
    // This file names the folders to look for them.
    for file in files.iter().filter(|f| !f.ends_with("tests/tests/doc_citations.rs")) {
        let text = fs::read_to_string(file).unwrap();
        let dir = file.parent().unwrap();
        for (n, line) in text.lines().enumerate() {
            let outside_physics =
                line.match_indices("physics.md").any(|(i, _)| !line[..i].ends_with("docs/"));
            let missing_md = md_names(line).into_iter().any(|name| {
                let base = name.rsplit('/').next().unwrap();
                ![root().join(name), root().join("docs").join(name), dir.join(name)]
                    .iter()
                    .any(|p| p.exists())
                    && !held.iter().any(|h| h == base)
                    && !written.contains(&base)
            });
            if outside_physics || missing_md || outside.iter().any(|o| line.contains(o)) {
                bad.push(format!(
                    "{}:{}: {}",
                    file.strip_prefix(root()).unwrap().display(),
                    n + 1,
                    line.trim()
                ));
            }
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The `.md` file names in `line`: runs of path characters ending in `.md` (not `.mdx`, not a
/// glob such as `*.md`).
fn md_names(line: &str) -> Vec<&str> {
    let is_path = |c: char| c.is_ascii_alphanumeric() || "_-./".contains(c);
    line.match_indices(".md")
        .filter(|(i, _)| !line[i + 3..].starts_with(|c: char| c.is_ascii_alphanumeric()))
        .filter_map(|(i, _)| {
            let start = line[..i]
                .char_indices()
                .rev()
                .find(|&(_, c)| !is_path(c))
                .map_or(0, |(j, c)| j + c.len_utf8());
            let name = &line[start..i + 3];
            (name.len() > 3 && !line[..start].ends_with('*')).then_some(name)
        })
        .collect()
}

fn short(section: &str) -> String {
    section.split_whitespace().take(3).collect::<Vec<_>>().join(" ")
}

#[test]
fn the_resolver_reads_numbers_names_and_paths() {
    let heads = vec!["3.3 One training step".to_owned(), "Configs".to_owned(), "1.0 Common".to_owned()];
    assert!(resolves("3.3 step 7", &heads));
    assert!(resolves("3.3, §3.4", &heads));
    assert!(resolves("1", &heads));
    assert!(!resolves("3.4", &heads));
    assert!(resolves("3", &["3.30 x".to_owned()]) && !resolves("3", &["30 x".to_owned()]));
    assert!(resolves("Configs): every", &heads));
    assert!(!resolves("Reads", &heads));
    assert_eq!(last_path("see (docs/backbone.md "), Some("docs/backbone.md".into()));
    assert_eq!(last_path("`results/point-robot/csro.md` "), Some("results/point-robot/csro.md".into()));
    assert_eq!(last_path("no file here"), None);
}
