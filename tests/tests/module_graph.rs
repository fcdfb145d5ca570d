//! No import cycles (ARCHITECTURE in the README, "Dependency direction"): over the `use` lines of
//! every library crate's non-test code, no module imports one that imports it back, neither file
//! by file nor between a crate's top-level modules. Methods depend on the backbone and protocols
//! on the backbone's interfaces, never the reverse.
//!
//! A module's `pub use` of its own descendants is a facade, not an import: it is followed to find
//! where a re-exported name lives, and is not an edge itself.

use std::collections::{BTreeMap, BTreeSet};
use std::fs;
use std::path::{Path, PathBuf};

/// A module path inside one crate, e.g. `["backbone", "learner"]`; the crate root is `[]`.
type ModPath = Vec<String>;

/// One crate's modules: their non-test source (comments removed) by module path.
struct Crate {
    modules: BTreeMap<ModPath, String>,
}

fn strip_comments(text: &str) -> String {
    text.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n")
}

/// The module path of `file` (relative to `src/`), or `None` for a binary's root.
fn module_path(rel: &Path) -> Option<ModPath> {
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    let last = parts.pop()?.trim_end_matches(".rs").to_owned();
    if parts.first().is_some_and(|p| p == "bin") || (parts.is_empty() && last == "main") {
        return None;
    }
    if last != "mod" && !(parts.is_empty() && last == "lib") {
        parts.push(last);
    }
    Some(parts)
}

/// Names of the child modules `text` declares under `#[cfg(test)]` (test-only files).
fn test_children(text: &str) -> BTreeSet<String> {
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    let mut out = BTreeSet::new();
    for pair in lines.windows(2) {
        if pair[0] == "#[cfg(test)]"
            && let Some(rest) = pair[1].strip_prefix("mod ").or_else(|| pair[1].strip_prefix("pub mod "))
            && let Some(name) = rest.strip_suffix(';')
        {
            out.insert(name.trim().to_owned());
        }
    }
    out
}

/// The source without its inline test module (by convention the last item of a file).
fn without_inline_tests(text: &str) -> &str {
    let mut search = 0;
    while let Some(i) = text[search..].find("#[cfg(test)]") {
        let at = search + i;
        let mut after = text[at + "#[cfg(test)]".len()..].trim_start();
        while after.starts_with("#[") {
            after = after.split_once('\n').map_or("", |(_, rest)| rest).trim_start();
        }
        if after.starts_with("mod ")
            && after.split(['{', ';']).next().is_some()
            && after.find('{') < after.find(';')
        {
            return &text[..at];
        }
        search = at + 1;
    }
    text
}

fn read_crate(src: &Path) -> Crate {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push(p);
            }
        }
    }
    let mut files = Vec::new();
    walk(src, &mut files);
    let mut raw = BTreeMap::new();
    for f in files {
        if let Some(path) = module_path(f.strip_prefix(src).unwrap()) {
            raw.insert(path, fs::read_to_string(&f).unwrap());
        }
    }
    let test_only: BTreeSet<ModPath> = raw
        .iter()
        .flat_map(|(p, text)| {
            test_children(text).into_iter().map(move |c| p.iter().cloned().chain([c]).collect::<ModPath>())
        })
        .collect();
    let modules = raw
        .into_iter()
        .filter(|(p, _)| !test_only.iter().any(|t| p.starts_with(t)))
        .map(|(p, text)| (p, strip_comments(without_inline_tests(&text))))
        .collect();
    Crate { modules }
}

/// Every `use` statement of `code`: whether it is `pub`, and its tree as written.
fn use_statements(code: &str) -> Vec<(bool, String)> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find("use ") {
        let before = &rest[..i];
        let line_start = before.rfind('\n').map_or(0, |n| n + 1);
        let prefix = before[line_start..].trim();
        let at_item = prefix.is_empty() || prefix.starts_with("pub");
        let end = rest[i..].find(';').map_or(rest.len(), |e| i + e);
        if at_item && (prefix.is_empty() || prefix == "pub" || prefix.starts_with("pub(")) {
            out.push((!prefix.is_empty(), rest[i + 4..end].split_whitespace().collect::<Vec<_>>().join(" ")));
        }
        rest = &rest[(i + 4).min(rest.len())..];
    }
    out
}

/// The full paths of a use tree (`a::{b, c::{d as e}}` → `a::b`, `a::c::d`), with the name each
/// binds.
fn expand(tree: &str) -> Vec<(Vec<String>, String)> {
    fn split_top(s: &str) -> Vec<&str> {
        let (mut depth, mut start, mut out) = (0, 0, Vec::new());
        for (i, c) in s.char_indices() {
            match c {
                '{' => depth += 1,
                '}' => depth -= 1,
                ',' if depth == 0 => {
                    out.push(s[start..i].trim());
                    start = i + 1;
                }
                _ => {}
            }
        }
        out.push(s[start..].trim());
        out.into_iter().filter(|x| !x.is_empty()).collect()
    }
    let tree = tree.trim();
    if let Some(open) = tree.find('{') {
        let head: Vec<String> = tree[..open]
            .trim_end_matches("::")
            .split("::")
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect();
        let inner = &tree[open + 1..tree.rfind('}').unwrap()];
        return split_top(inner)
            .into_iter()
            .flat_map(|part| {
                expand(part).into_iter().map(|(p, name)| {
                    let full: Vec<String> =
                        head.iter().cloned().chain(p.into_iter().filter(|s| s != "self")).collect();
                    let name = if name == "self" { full.last().cloned().unwrap_or_default() } else { name };
                    (full, name)
                })
            })
            .collect();
    }
    let (path, alias) = match tree.split_once(" as ") {
        Some((p, a)) => (p, Some(a.trim().to_owned())),
        None => (tree, None),
    };
    let segs: Vec<String> = path.split("::").map(|s| s.trim().to_owned()).collect();
    let name = alias.unwrap_or_else(|| segs.last().cloned().unwrap_or_default());
    vec![(segs, name)]
}

/// `segs` made absolute from `from` (`crate`, `super`, `self`); `None` for another crate's path.
fn absolute(from: &ModPath, segs: &[String]) -> Option<Vec<String>> {
    let mut base: Vec<String> = match segs.first().map(String::as_str) {
        Some("crate") => Vec::new(),
        Some("self") => from.clone(),
        Some("super") => from[..from.len().saturating_sub(1)].to_vec(),
        _ => return None,
    };
    let mut rest = &segs[1..];
    while rest.first().is_some_and(|s| s == "super") {
        base.pop();
        rest = &rest[1..];
    }
    base.extend(rest.iter().cloned());
    Some(base)
}

impl Crate {
    /// The module a path's item lives in: the longest module prefix, followed through the
    /// facades' re-exports.
    fn resolve(
        &self,
        facades: &BTreeMap<ModPath, BTreeMap<String, Vec<String>>>,
        path: &[String],
    ) -> ModPath {
        let mut k = path.len();
        while k > 0 && !self.modules.contains_key(&path[..k]) {
            k -= 1;
        }
        let module = path[..k].to_vec();
        if let Some(item) = path.get(k)
            && let Some(target) = facades.get(&module).and_then(|f| f.get(item))
            && target.as_slice() != path
        {
            return self.resolve(facades, target);
        }
        module
    }

    /// Edges between modules from their `use` lines.
    fn edges(&self) -> BTreeSet<(ModPath, ModPath)> {
        // Facades: a module's `pub use` of its own descendants, name → full path.
        let mut facades: BTreeMap<ModPath, BTreeMap<String, Vec<String>>> = BTreeMap::new();
        for (m, code) in &self.modules {
            for (is_pub, tree) in use_statements(code) {
                for (segs, name) in expand(&tree) {
                    if let Some(abs) = absolute(m, &segs)
                        && is_pub
                        && abs.len() > m.len() + 1
                        && abs.starts_with(m)
                    {
                        facades.entry(m.clone()).or_default().insert(name, abs);
                    }
                }
            }
        }
        let mut edges = BTreeSet::new();
        for (m, code) in &self.modules {
            for (is_pub, tree) in use_statements(code) {
                for (segs, _) in expand(&tree) {
                    let Some(abs) = absolute(m, &segs) else { continue };
                    if is_pub && abs.len() > m.len() + 1 && abs.starts_with(m) {
                        continue;
                    }
                    let target = self.resolve(&facades, &abs);
                    if &target != m {
                        edges.insert((m.clone(), target));
                    }
                }
            }
        }
        edges
    }
}

/// The cycles of a directed graph: every strongly connected component with more than one node.
fn cycles<N: Ord + Clone>(edges: &BTreeSet<(N, N)>) -> Vec<Vec<N>> {
    let nodes: BTreeSet<N> = edges.iter().flat_map(|(a, b)| [a.clone(), b.clone()]).collect();
    let reach = |from: &N| {
        let mut seen = BTreeSet::new();
        let mut stack = vec![from.clone()];
        while let Some(n) = stack.pop() {
            for (a, b) in edges {
                if *a == n && seen.insert(b.clone()) {
                    stack.push(b.clone());
                }
            }
        }
        seen
    };
    let reach: BTreeMap<N, BTreeSet<N>> = nodes.iter().map(|n| (n.clone(), reach(n))).collect();
    let mut done = BTreeSet::new();
    let mut out = Vec::new();
    for n in &nodes {
        if done.contains(n) {
            continue;
        }
        let scc: Vec<N> = nodes
            .iter()
            .filter(|m| *m == n || (reach[n].contains(*m) && reach[*m].contains(n)))
            .cloned()
            .collect();
        done.extend(scc.iter().cloned());
        if scc.len() > 1 {
            out.push(scc);
        }
    }
    out
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap();
    let mut problems = Vec::new();
    let mut counted = 0;
    for name in ["kernels", "sim", "agents", "benchmark"] {
        let krate = read_crate(&root.join(name).join("src"));
        let edges = krate.edges();
        counted += edges.len();
        let show = |m: &ModPath| {
            if m.is_empty() { format!("{name}::(root)") } else { format!("{name}::{}", m.join("::")) }
        };
        for scc in cycles(&edges) {
            problems.push(format!("files: {}", scc.iter().map(show).collect::<Vec<_>>().join(" ⇄ ")));
        }
        let top: BTreeSet<(ModPath, ModPath)> = edges
            .iter()
            .map(|(a, b)| (a.iter().take(1).cloned().collect(), b.iter().take(1).cloned().collect()))
            .filter(|(a, b): &(ModPath, ModPath)| a != b && !a.is_empty() && !b.is_empty())
            .collect();
        for scc in cycles(&top) {
            problems
                .push(format!("top-level modules: {}", scc.iter().map(show).collect::<Vec<_>>().join(" ⇄ ")));
        }
    }
    assert!(counted > 200, "only {counted} import edges found: the parser reads too little");
    assert!(problems.is_empty(), "import cycles:\n{}", problems.join("\n"));
}

#[test]
fn the_parser_sees_groups_aliases_super_and_facades() {
    let got = expand("crate::backbone::{ContextLayout, method::{Method as M, self}}");
    let paths: Vec<String> = got.iter().map(|(p, n)| format!("{}={n}", p.join("::"))).collect();
    assert_eq!(
        paths,
        [
            "crate::backbone::ContextLayout=ContextLayout",
            "crate::backbone::method::Method=M",
            "crate::backbone::method=method"
        ]
    );
    let from: ModPath = vec!["protocol".into(), "idaq".into()];
    assert_eq!(
        absolute(&from, &["super".into(), "collect".into(), "X".into()]).unwrap(),
        ["protocol", "collect", "X"]
    );
    assert!(absolute(&from, &["burn".into(), "tensor".into()]).is_none());
    let code = "pub use a::{X, Y};\nuse super::Z;\nfn f() { let reuse = 1; }\n#[cfg(test)]\nmod tests {\n    use crate::w::V;\n}\n";
    let stmts = use_statements(&strip_comments(without_inline_tests(code)));
    assert_eq!(stmts, [(true, "a::{X, Y}".to_owned()), (false, "super::Z".to_owned())]);
    let edges: BTreeSet<(u8, u8)> = [(1, 2), (2, 3), (3, 1), (3, 4)].into_iter().collect();
    assert_eq!(cycles(&edges), vec![vec![1, 2, 3]]);
}
