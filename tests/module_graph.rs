//! The module graph, drawn from the source: every `use` line and every `crate::` / `super::`
//! path of `src/` (tests excluded) is an arrow from the file it is in to the file that
//! defines what it names, following re-exports through `mod.rs`. Two properties hold:
//!
//! - no circle between files (a file can be understood, and changed, from the ones below it);
//! - between the top-level modules every arrow points down the pipeline of [`LAYERS`]
//!   (spec -> plan -> run -> store -> analysis -> report -> diff, on the networks and robots).
//!
//! The graph is drawn in `docs/architecture.md`, between the `module-graph` markers; this test
//! fails when that drawing is stale, and `just module-graph` redraws it.
//!
//! The scanner is written here rather than taken from `syn`: a `syn` dev-dependency would turn
//! on features of the `syn` the proc macros build with, and `cargo test --release` would
//! compile them again instead of reusing the release build.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The top-level modules from the bottom up: a module may use only those before it.
const LAYERS: &[&str] = &[
    "nn", "env", "arch", "run", "ddpg", "sac", "ppo", "td3", "spec", "store", "grid", "analysis",
    "render", "report", "diff", "bench", "cli",
];

/// The algorithms: siblings on the shared run layer (`run`), none importing another.
const ALGORITHMS: &[&str] = &["ddpg", "sac", "ppo", "td3"];

/// The only modules that may name an algorithm's module: `spec`, the one place that lists the
/// algorithms (`spec::algorithm` maps each to its config and trainer, the stored cell form and
/// the spec reader read each config by name), and `cli`, for the commands that are one
/// algorithm's own (`wsrl train`, `wsrl arch`, `wsrl bench update`). Every stage (store,
/// grid, analysis, render, report, diff, bench) goes through `spec::Algorithm`.
const NAME_ALGORITHMS: &[&str] = &["spec", "cli"];

const BEGIN: &str =
    "<!-- module-graph:begin (drawn by tests/module_graph.rs; `just module-graph` redraws it) -->";
const END: &str = "<!-- module-graph:end -->";

/// A module path below the crate root (`["env", "robot"]`); the root is `[]`.
type Module = Vec<String>;

fn name(m: &[String]) -> String {
    if m.is_empty() {
        "crate".into()
    } else {
        m.join("::")
    }
}

/// Every non-test source file of the library, by module path.
fn modules(src: &Path) -> BTreeMap<Module, PathBuf> {
    let mut out = BTreeMap::new();
    let mut stack = vec![src.to_path_buf()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let p = entry.unwrap().path();
            if p.is_dir() {
                stack.push(p);
                continue;
            }
            if p.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let rel = p.strip_prefix(src).unwrap().with_extension("");
            let mut segs: Vec<String> = rel
                .components()
                .map(|c| c.as_os_str().to_string_lossy().into_owned())
                .collect();
            match segs.last().map(String::as_str) {
                Some("main") if segs.len() == 1 => continue,
                Some("tests") => continue,
                Some("lib") if segs.len() == 1 => segs.clear(),
                Some("mod") => {
                    segs.pop();
                }
                _ => {}
            }
            out.insert(segs, p);
        }
    }
    out
}

/// The source without comments, string and char literals, and inline `mod tests { .. }`.
fn strip(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == b'/' && next == Some(b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if c == b'/' && next == Some(b'*') {
            i += 2;
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if c == b'r' && (next == Some(b'"') || next == Some(b'#')) && !ident_before(b, i) {
            // Raw string: r"..", r#".."#, ...
            let mut j = i + 1;
            let mut hashes = 0;
            while j < b.len() && b[j] == b'#' {
                hashes += 1;
                j += 1;
            }
            if j < b.len() && b[j] == b'"' {
                let close: Vec<u8> = std::iter::once(b'"')
                    .chain(std::iter::repeat_n(b'#', hashes))
                    .collect();
                j += 1;
                while j < b.len() && !b[j..].starts_with(&close) {
                    j += 1;
                }
                i = j + close.len();
                out.push_str("\"\"");
            } else {
                out.push('r');
                i += 1;
            }
        } else if c == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
            out.push_str("\"\"");
        } else if c == b'\'' {
            // A char literal ('x', '\n', '\'') or a lifetime ('a).
            if next == Some(b'\\') {
                i += 2;
                while i < b.len() && b[i] != b'\'' {
                    i += 1;
                }
                i += 1;
            } else if b.get(i + 2) == Some(&b'\'') {
                i += 3;
            } else {
                out.push('\'');
                i += 1;
            }
        } else {
            let ch = text[i..].chars().next().unwrap();
            out.push(ch);
            i += ch.len_utf8();
        }
    }
    cut_test_modules(&out)
}

fn ident_before(b: &[u8], i: usize) -> bool {
    i > 0 && (b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'_')
}

/// Drops every `#[cfg(test)]`-gated `mod .. { .. }` (braces are balanced once literals are
/// gone).
fn cut_test_modules(s: &str) -> String {
    let mut out = s.to_string();
    while let Some(at) = out.find("#[cfg(test)]") {
        let rest = &out[at..];
        let Some(open) = rest.find('{') else { break };
        let is_mod = rest[..open].contains("mod ") && !rest[..open].contains(';');
        let end = if is_mod {
            let mut depth = 0;
            let mut end = rest.len();
            for (k, ch) in rest[open..].char_indices() {
                match ch {
                    '{' => depth += 1,
                    '}' => {
                        depth -= 1;
                        if depth == 0 {
                            end = open + k + 1;
                            break;
                        }
                    }
                    _ => {}
                }
            }
            end
        } else {
            "#[cfg(test)]".len()
        };
        out.replace_range(at..at + end, " ");
    }
    out
}

/// `a::{b, c::{d, e}}` as `a::b`, `a::c::d`, `a::c::e`; `as` renames dropped.
fn expand(tree: &str) -> Vec<String> {
    let tree = tree.trim();
    let Some(open) = tree.find('{') else {
        let t = tree.split(" as ").next().unwrap_or(tree).trim();
        return vec![t.split_whitespace().collect::<String>()];
    };
    let close = tree.rfind('}').unwrap();
    let prefix: String = tree[..open].split_whitespace().collect();
    let mut parts = Vec::new();
    let (mut depth, mut start) = (0, open + 1);
    for (k, ch) in tree[open + 1..close].char_indices() {
        let k = open + 1 + k;
        match ch {
            '{' => depth += 1,
            '}' => depth -= 1,
            ',' if depth == 0 => {
                parts.push(&tree[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    parts.push(&tree[start..close]);
    parts
        .into_iter()
        .filter(|p| !p.trim().is_empty())
        .flat_map(expand)
        .map(|p| format!("{prefix}{p}"))
        .collect()
}

/// The `use` trees of a stripped file: `(offset, is a pub re-export, tree)`.
fn use_trees(s: &str) -> Vec<(usize, bool, String)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = s[from..].find("use ") {
        let at = from + k;
        from = at + 4;
        if ident_before(s.as_bytes(), at) {
            continue;
        }
        let Some(semi) = s[at..].find(';') else { break };
        let last = s[..at].split_whitespace().next_back().unwrap_or("");
        let public = last == "pub" || last.starts_with("pub(");
        out.push((at, public, s[at + 4..at + semi].to_string()));
        from = at + semi;
    }
    out
}

/// The inline modules of a stripped file (`mod avx { .. }`): name and byte range.
fn inline_modules(s: &str) -> Vec<(String, std::ops::Range<usize>)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(k) = s[from..].find("mod ") {
        let at = from + k;
        from = at + 4;
        if ident_before(b, at) {
            continue;
        }
        let rest = &s[at + 4..];
        let name: String = rest
            .trim_start()
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '_')
            .collect();
        let after = rest.trim_start()[name.len()..].trim_start();
        if name.is_empty() || !after.starts_with('{') {
            continue;
        }
        let open = s.len() - after.len();
        let mut depth = 0;
        for (k, ch) in s[open..].char_indices() {
            match ch {
                '{' => depth += 1,
                '}' => {
                    depth -= 1;
                    if depth == 0 {
                        out.push((name.clone(), open..open + k));
                        break;
                    }
                }
                _ => {}
            }
        }
    }
    out
}

/// The module a position of a file is in: the file's module plus the inline modules around it.
fn module_at(file: &[String], inline: &[(String, std::ops::Range<usize>)], at: usize) -> Module {
    let mut m = file.to_vec();
    m.extend(
        inline
            .iter()
            .filter(|(_, r)| r.contains(&at))
            .map(|(n, _)| n.clone()),
    );
    m
}

/// Every `crate::..`, `$crate::..` and `super::..` path outside `use` lines, with its offset.
fn inline_paths(s: &str) -> Vec<(usize, String)> {
    let b = s.as_bytes();
    let mut out = Vec::new();
    for key in ["crate::", "super::"] {
        let mut from = 0;
        while let Some(k) = s[from..].find(key) {
            let at = from + k;
            from = at + key.len();
            if ident_before(b, at) {
                continue;
            }
            let mut end = at;
            while end < b.len()
                && (b[end].is_ascii_alphanumeric() || b[end] == b'_' || b[end] == b':')
            {
                end += 1;
            }
            out.push((at, s[at..end].trim_end_matches(':').to_string()));
        }
    }
    out
}

struct Crate {
    modules: BTreeMap<Module, PathBuf>,
    /// Per module: item name -> the path it re-exports.
    reexports: BTreeMap<Module, BTreeMap<String, Vec<String>>>,
}

impl Crate {
    /// The module that defines what `path` (as written in module `cur`) names, or `None` for
    /// another crate.
    fn resolve(&self, cur: &[String], path: &[String], depth: usize) -> Option<Module> {
        let mut segs: &[String] = path;
        let mut m: Module = match segs.first()?.as_str() {
            "crate" | "$crate" => {
                segs = &segs[1..];
                Vec::new()
            }
            "super" => {
                let mut m = cur.to_vec();
                while segs.first().is_some_and(|s| s == "super") {
                    m.pop();
                    segs = &segs[1..];
                }
                m
            }
            "self" => {
                segs = &segs[1..];
                cur.to_vec()
            }
            first => {
                let mut child = cur.to_vec();
                child.push(first.to_string());
                if !self.modules.contains_key(&child) {
                    return None;
                }
                cur.to_vec()
            }
        };
        while let Some(s) = segs.first() {
            let mut child = m.clone();
            child.push(s.clone());
            if !self.modules.contains_key(&child) {
                break;
            }
            m = child;
            segs = &segs[1..];
        }
        // An item re-exported by a facade is defined where the re-export points.
        if let (Some(item), true) = (segs.first(), depth < 8)
            && let Some(target) = self.reexports.get(&m).and_then(|r| r.get(item))
            && let Some(def) = self.resolve(&m, target, depth + 1)
            && def != m
        {
            return Some(def);
        }
        Some(m)
    }
}

/// The arrows between files: module -> the modules it uses.
fn graph(src: &Path) -> BTreeMap<Module, BTreeSet<Module>> {
    let modules = modules(src);
    let text: BTreeMap<Module, String> = modules
        .iter()
        .map(|(m, p)| (m.clone(), strip(&std::fs::read_to_string(p).unwrap())))
        .collect();
    let split = |p: &str| -> Vec<String> {
        p.split("::")
            .filter(|s| !s.is_empty() && *s != "*" && *s != "self")
            .map(str::to_string)
            .collect()
    };
    let mut reexports: BTreeMap<Module, BTreeMap<String, Vec<String>>> = BTreeMap::new();
    for (m, s) in &text {
        for (_, public, tree) in use_trees(s) {
            if public {
                for p in expand(&tree) {
                    let segs = split(&p);
                    if let Some(last) = segs.last() {
                        reexports
                            .entry(m.clone())
                            .or_default()
                            .insert(last.clone(), segs);
                    }
                }
            }
        }
    }
    let krate = Crate { modules, reexports };
    let mut edges: BTreeMap<Module, BTreeSet<Module>> = BTreeMap::new();
    for (m, s) in &text {
        let facade = krate.modules[m].ends_with("mod.rs") || krate.modules[m].ends_with("lib.rs");
        let inline = inline_modules(s);
        let mut paths: Vec<(Module, String)> = Vec::new();
        let mut rest = s.clone();
        for (at, public, tree) in use_trees(s) {
            // Blank the `use` line out (same length, so offsets stay) for the inline scan.
            let len = "use ".len() + tree.len() + 1;
            rest.replace_range(at..at + len, &" ".repeat(len));
            // A facade's re-exports are its interface, not a use.
            if !(facade && public) {
                let here = module_at(m, &inline, at);
                paths.extend(expand(&tree).into_iter().map(|p| (here.clone(), p)));
            }
        }
        for (at, p) in inline_paths(&rest) {
            paths.push((module_at(m, &inline, at), p));
        }
        let out = edges.entry(m.clone()).or_default();
        for (here, p) in paths {
            let segs = split(&p);
            if segs.is_empty() {
                continue;
            }
            // The file that defines it; one that lands in this file is no arrow.
            if let Some(mut t) = krate.resolve(&here, &segs, 0) {
                while !t.is_empty() && !krate.modules.contains_key(&t) {
                    t.pop();
                }
                if t != *m && !t.is_empty() {
                    out.insert(t);
                }
            }
        }
    }
    edges
}

/// A circle of files, if there is one.
fn find_cycle(edges: &BTreeMap<Module, BTreeSet<Module>>) -> Option<Vec<Module>> {
    #[derive(Clone, Copy, PartialEq)]
    enum Mark {
        New,
        Open,
        Done,
    }
    fn visit(
        v: &Module,
        edges: &BTreeMap<Module, BTreeSet<Module>>,
        mark: &mut BTreeMap<Module, Mark>,
        path: &mut Vec<Module>,
    ) -> Option<Vec<Module>> {
        mark.insert(v.clone(), Mark::Open);
        path.push(v.clone());
        for w in edges.get(v).into_iter().flatten() {
            match mark.get(w).copied().unwrap_or(Mark::New) {
                Mark::Open => {
                    let from = path.iter().position(|x| x == w).unwrap();
                    let mut c = path[from..].to_vec();
                    c.push(w.clone());
                    return Some(c);
                }
                Mark::New => {
                    if let Some(c) = visit(w, edges, mark, path) {
                        return Some(c);
                    }
                }
                Mark::Done => {}
            }
        }
        path.pop();
        mark.insert(v.clone(), Mark::Done);
        None
    }
    let mut mark = BTreeMap::new();
    for v in edges.keys() {
        if mark.get(v).copied().unwrap_or(Mark::New) == Mark::New
            && let Some(c) = visit(v, edges, &mut mark, &mut Vec::new())
        {
            return Some(c);
        }
    }
    None
}

/// Arrows between top-level modules.
fn top_level(edges: &BTreeMap<Module, BTreeSet<Module>>) -> BTreeMap<String, BTreeSet<String>> {
    let mut out: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for (a, bs) in edges {
        let Some(x) = a.first() else { continue };
        for b in bs {
            if let Some(y) = b.first()
                && x != y
            {
                out.entry(x.clone()).or_default().insert(y.clone());
            }
        }
    }
    out
}

/// The drawing: the top-level graph as Mermaid, then each directory's files and what they use.
fn draw(edges: &BTreeMap<Module, BTreeSet<Module>>) -> String {
    let top = top_level(edges);
    let mut s = String::from("```mermaid\nflowchart TD\n");
    for layer in LAYERS.iter().rev() {
        for to in top.get(*layer).into_iter().flatten() {
            s += &format!("    {layer} --> {to}\n");
        }
    }
    s += "```\n\nWithin each module, each file and the files of the same module it uses:\n\n";
    s += "| module | file | uses |\n|---|---|---|\n";
    for layer in LAYERS {
        for (m, uses) in edges {
            if m.len() != 2 || m[0] != *layer {
                continue;
            }
            let inner: Vec<String> = uses
                .iter()
                .filter(|u| u.first() == m.first())
                .map(|u| {
                    if u.len() == 1 {
                        "(mod)".to_string()
                    } else {
                        u[1..].join("::")
                    }
                })
                .collect();
            s += &format!("| {} | {} | {} |\n", m[0], m[1], inner.join(", "));
        }
    }
    s
}

#[test]
fn no_circle_and_every_arrow_points_down() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let edges = graph(&root.join("src"));
    assert!(
        edges.len() > 50 && edges.values().map(BTreeSet::len).sum::<usize>() > 200,
        "the scanner found too little: {} files, {} arrows",
        edges.len(),
        edges.values().map(BTreeSet::len).sum::<usize>()
    );

    if let Some(c) = find_cycle(&edges) {
        let c: Vec<String> = c.iter().map(|m| name(m)).collect();
        panic!("a circle between files: {}", c.join(" -> "));
    }

    let rank = |m: &str| LAYERS.iter().position(|l| *l == m);
    let mut upward = Vec::new();
    for (a, bs) in top_level(&edges) {
        let ra = rank(&a).unwrap_or_else(|| panic!("module `{a}` is not in LAYERS: place it"));
        for b in bs {
            let rb = rank(&b).unwrap_or_else(|| panic!("module `{b}` is not in LAYERS: place it"));
            if rb >= ra {
                let files: Vec<String> = edges
                    .iter()
                    .filter(|(m, us)| {
                        m.first() == Some(&a) && us.iter().any(|u| u.first() == Some(&b))
                    })
                    .map(|(m, _)| name(m))
                    .collect();
                upward.push(format!("{a} -> {b} (from {})", files.join(", ")));
            }
        }
    }
    assert!(
        upward.is_empty(),
        "arrows that point up the layers: {upward:#?}"
    );

    let drawing = draw(&edges);
    let doc_path = root.join("docs/architecture.md");
    let doc = std::fs::read_to_string(&doc_path).unwrap_or_default();
    let drawn = doc
        .split_once(BEGIN)
        .and_then(|(_, rest)| rest.split_once(END))
        .map(|(inner, _)| inner.trim().to_string());
    if std::env::var_os("WSRL_DRAW_MODULE_GRAPH").is_some() {
        let (head, tail) = match doc.split_once(BEGIN) {
            Some((head, rest)) => (
                head.to_string(),
                rest.split_once(END).map_or("", |(_, t)| t).to_string(),
            ),
            None => (doc.clone(), "\n".to_string()),
        };
        std::fs::write(
            &doc_path,
            format!("{head}{BEGIN}\n\n{drawing}\n{END}{tail}"),
        )
        .unwrap();
    } else {
        assert_eq!(
            drawn.as_deref(),
            Some(drawing.trim()),
            "docs/architecture.md's module graph is stale: `just module-graph` redraws it"
        );
    }
}

#[test]
fn only_the_spec_and_the_cli_name_an_algorithm() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let edges = graph(&root.join("src"));
    let mut named = Vec::new();
    for (m, uses) in &edges {
        let Some(from) = m.first() else { continue };
        for algorithm in ALGORITHMS {
            let uses_it = uses
                .iter()
                .any(|u| u.first().is_some_and(|x| x == algorithm));
            if uses_it && from != algorithm && !NAME_ALGORITHMS.contains(&from.as_str()) {
                named.push(format!("{} -> {algorithm}", name(m)));
            }
        }
    }
    assert!(
        named.is_empty(),
        "files outside {NAME_ALGORITHMS:?} that import an algorithm (go through \
         `spec::Algorithm` and `run::WithAgent` instead): {named:#?}"
    );
}

#[test]
fn the_scanner_reads_use_trees_and_skips_literals() {
    assert_eq!(
        expand("super::{a::B, c::{D, E as F}}"),
        ["super::a::B", "super::c::D", "super::c::E"]
    );
    let s = strip(
        "use crate::a; // use crate::b;\nlet s = \"crate::c\"; let c = '\"'; fn f<'a>() {}\n#[cfg(test)]\nmod tests { use crate::d; }\n",
    );
    assert_eq!(use_trees(&s), [(0, false, "crate::a".to_string())]);
    // Only the `use` line's path is left: the comment's and the string's are gone.
    assert_eq!(inline_paths(&s), [(4, "crate::a".to_string())], "{s}");
    assert!(s.contains("fn f<'a>()"));
}
