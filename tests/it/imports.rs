//! The house is drawn as it is (issue #14): no two files of `src/` depend on each other, directly or
//! round a loop, and no two top-level modules do either (`config` <-> `motion` was one such loop).
//!
//! A file depends on another when its code names an item there through a path: `crate::a::b`,
//! `super::x`, `self::x`, or a child module declared with `mod child;`. Two things do not count:
//! a parent's `pub use child::Item` (a facade re-exporting what its children define, the usual shape
//! of a `mod.rs`), and code inside `#[cfg(test)]` modules (a test may use whatever it checks).
//! Doc comments and string literals are stripped first so a sentence naming a module is no edge.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::invariants::rust_files;

/// A module path below the crate root, e.g. `["motion", "cmu"]`; the crate root is `[]`.
type ModPath = Vec<String>;

/// The module a file under `src/` defines: `motion/cmu/mod.rs` and `motion/cmu.rs` are both
/// `motion::cmu`; `lib.rs` and `main.rs` are the root.
fn module_of(rel: &Path) -> ModPath {
    let mut parts: Vec<String> = rel
        .iter()
        .map(|s| s.to_string_lossy().into_owned())
        .collect();
    if let Some(last) = parts.last_mut() {
        *last = last.trim_end_matches(".rs").to_string();
    }
    if parts.last().is_some_and(|l| l == "mod") {
        parts.pop();
    }
    if parts.len() == 1 && (parts[0] == "lib" || parts[0] == "main") {
        parts.clear();
    }
    parts
}

/// Source with comments, string and char literals blanked (kept as spaces so nothing joins up).
fn code_only(src: &str) -> String {
    let b: Vec<char> = src.chars().collect();
    let mut out = String::with_capacity(src.len());
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        let next = b.get(i + 1).copied();
        if c == '/' && next == Some('/') {
            while i < b.len() && b[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < b.len() {
                if b[i] == '/' && b.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if b[i] == '*' && b.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    i += 1;
                }
            }
            out.push(' ');
        } else if c == 'r' && (next == Some('"') || next == Some('#')) && !prev_ident(&b, i) {
            // Raw string r"..." or r#"..."#.
            let mut j = i + 1;
            let mut hashes = 0;
            while b.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if b.get(j) != Some(&'"') {
                out.push(c);
                i += 1;
                continue;
            }
            j += 1;
            'raw: while j < b.len() {
                if b[j] == '"' && (0..hashes).all(|k| b.get(j + 1 + k) == Some(&'#')) {
                    j += 1 + hashes;
                    break 'raw;
                }
                j += 1;
            }
            i = j;
            out.push(' ');
        } else if c == '"' {
            i += 1;
            while i < b.len() && b[i] != '"' {
                if b[i] == '\\' {
                    i += 1;
                }
                i += 1;
            }
            i += 1;
            out.push(' ');
        } else if c == '\'' && b.get(i + 2) == Some(&'\'') {
            i += 3;
            out.push(' ');
        } else if c == '\'' && next == Some('\\') {
            // '\n', '\u{..}'
            let mut j = i + 2;
            while j < b.len() && b[j] != '\'' {
                j += 1;
            }
            i = j + 1;
            out.push(' ');
        } else {
            out.push(c);
            i += 1;
        }
    }
    out
}

fn prev_ident(b: &[char], i: usize) -> bool {
    i > 0 && (b[i - 1].is_alphanumeric() || b[i - 1] == '_')
}

/// Remove `#[cfg(test)] mod name { ... }` blocks.
fn without_test_modules(code: &str) -> String {
    let mut s = code.to_string();
    loop {
        let Some(at) = s.find("#[cfg(test)]") else {
            return s;
        };
        let after = &s[at + "#[cfg(test)]".len()..];
        let trimmed = after.trim_start();
        let is_mod = trimmed.starts_with("mod ") || trimmed.starts_with("pub mod ");
        let brace = trimmed.find('{');
        let semi = trimmed.find(';');
        let end = match (is_mod, brace) {
            (true, Some(bi)) if semi.is_none_or(|si| bi < si) => {
                let start = at + "#[cfg(test)]".len() + (after.len() - trimmed.len()) + bi;
                let mut depth = 0usize;
                let mut end = s.len();
                for (k, ch) in s[start..].char_indices() {
                    match ch {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = start + k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                end
            }
            // A test-only item that is not a module block (`#[cfg(test)] mod tests;`, a fn):
            // drop just the attribute and the next item up to `;` or its block end is overkill;
            // dropping the attribute keeps the item as ordinary code, which errs on the strict side.
            _ => at + "#[cfg(test)]".len(),
        };
        s.replace_range(at..end, " ");
    }
}

/// Child modules a file declares (`mod x;`, `pub mod x;`, `pub(crate) mod x;`, inline `mod x {`).
fn declared_children(code: &str) -> BTreeSet<String> {
    let toks = tokens(code);
    let mut out = BTreeSet::new();
    for w in toks.windows(2) {
        if w[0] == "mod" && is_ident(&w[1]) {
            out.insert(w[1].clone());
        }
    }
    out
}

fn is_ident(t: &str) -> bool {
    t.chars()
        .next()
        .is_some_and(|c| c.is_alphabetic() || c == '_')
        && t.chars().all(|c| c.is_alphanumeric() || c == '_')
}

/// Identifiers and the punctuation that matters to paths: `::`, `{`, `}`, `,`, `;`, `*`.
fn tokens(code: &str) -> Vec<String> {
    let mut out = Vec::new();
    let b: Vec<char> = code.chars().collect();
    let mut i = 0;
    while i < b.len() {
        let c = b[i];
        if c.is_alphabetic() || c == '_' {
            let mut j = i;
            while j < b.len() && (b[j].is_alphanumeric() || b[j] == '_') {
                j += 1;
            }
            out.push(b[i..j].iter().collect());
            i = j;
        } else if c == ':' && b.get(i + 1) == Some(&':') {
            out.push("::".into());
            i += 2;
        } else if matches!(c, '{' | '}' | ',' | ';' | '*' | '#' | '[' | ']' | '(' | ')') {
            out.push(c.to_string());
            i += 1;
        } else if c.is_ascii_digit() {
            let mut j = i;
            while j < b.len() && (b[j].is_alphanumeric() || b[j] == '_' || b[j] == '.') {
                j += 1;
            }
            i = j;
            out.push("0".into());
        } else {
            if !c.is_whitespace() {
                out.push(c.to_string());
            }
            i += 1;
        }
    }
    out
}

/// Every path a file names, as (leading segments, whether it sits in a `pub use`). Grouped imports
/// are expanded: `use crate::{a::b, c::{d, e}}` names `crate::a::b`, `crate::c::d`, `crate::c::e`.
fn paths_named(code: &str) -> Vec<(Vec<String>, bool)> {
    let toks = tokens(code);
    let mut out = Vec::new();
    let mut i = 0;
    while i < toks.len() {
        if toks[i] == "use" {
            let public = i > 0
                && (toks[i - 1] == "pub" || (toks[i - 1] == ")" && i >= 4 && toks[i - 4] == "pub"));
            let mut j = i + 1;
            while j < toks.len() && toks[j] != ";" {
                j += 1;
            }
            expand_use(&toks[i + 1..j], &[], public, &mut out);
            i = j + 1;
            continue;
        }
        // A path expression: ident (:: ident)+ not preceded by `::` (so we see each path once).
        if is_ident(&toks[i])
            && toks.get(i + 1).is_some_and(|t| t == "::")
            && (i == 0 || toks[i - 1] != "::")
        {
            let mut segs = vec![toks[i].clone()];
            let mut j = i + 1;
            while j + 1 < toks.len() && toks[j] == "::" && is_ident(&toks[j + 1]) {
                segs.push(toks[j + 1].clone());
                j += 2;
            }
            out.push((segs, false));
            i = j;
            continue;
        }
        i += 1;
    }
    out
}

fn expand_use(
    toks: &[String],
    prefix: &[String],
    public: bool,
    out: &mut Vec<(Vec<String>, bool)>,
) {
    // Split toks at top-level commas, each item is `seg :: seg :: ( {group} | * | ident [as x] )`.
    let mut depth = 0;
    let mut start = 0;
    let mut items = Vec::new();
    for (k, t) in toks.iter().enumerate() {
        match t.as_str() {
            "{" => depth += 1,
            "}" => depth -= 1,
            "," if depth == 0 => {
                items.push(&toks[start..k]);
                start = k + 1;
            }
            _ => {}
        }
    }
    items.push(&toks[start..]);
    for item in items {
        let mut segs = prefix.to_vec();
        let mut k = 0;
        while k < item.len() {
            let t = &item[k];
            if t == "{" {
                let inner = &item[k + 1..item.len().saturating_sub(1)];
                expand_use(inner, &segs, public, out);
                segs.clear();
                break;
            } else if t == "as" {
                break;
            } else if is_ident(t) {
                segs.push(t.clone());
            }
            k += 1;
        }
        // `use a::b::{self, C}` names `a::b` itself.
        if segs.last().is_some_and(|s| s == "self") {
            segs.pop();
        }
        if !segs.is_empty() {
            out.push((segs, public));
        }
    }
}

/// The file module a path names, from `module` with `children` declared: the longest prefix of
/// the absolute path that is a file. `None` for paths into other crates or `std`.
fn resolve(
    module: &ModPath,
    children: &BTreeSet<String>,
    segs: &[String],
    files: &BTreeSet<ModPath>,
    crate_names: &[&str],
) -> Option<(ModPath, bool)> {
    let first = segs.first()?;
    let (mut abs, rest, via_child): (ModPath, &[String], bool) =
        if first == "crate" || crate_names.contains(&first.as_str()) {
            (Vec::new(), &segs[1..], false)
        } else if first == "super" {
            let mut m = module.clone();
            let mut k = 0;
            while segs.get(k).is_some_and(|s| s == "super") {
                m.pop();
                k += 1;
            }
            (m, &segs[k..], false)
        } else if first == "self" {
            (module.clone(), &segs[1..], false)
        } else if children.contains(first) {
            (module.clone(), segs, true)
        } else {
            return None;
        };
    abs.extend(rest.iter().cloned());
    (0..=abs.len())
        .rev()
        .map(|k| abs[..k].to_vec())
        .find(|p| files.contains(p))
        .map(|p| (p, via_child))
}

/// The file-level dependency graph of the tree under `src`.
fn graph(sources: &[(ModPath, String)]) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
    let files: BTreeSet<ModPath> = sources.iter().map(|(m, _)| m.clone()).collect();
    let mut edges: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for (module, src) in sources {
        let code = without_test_modules(&code_only(src));
        let children = declared_children(&code);
        let e = edges.entry(module.clone()).or_default();
        for (segs, public) in paths_named(&code) {
            let Some((target, via_child)) =
                resolve(module, &children, &segs, &files, &["embodied_nav_mcp"])
            else {
                continue;
            };
            // A facade re-exporting its own descendants is no dependency of the parent.
            let descendant = target.len() > module.len() && target.starts_with(module);
            if target == *module || (public && descendant) || (via_child && public) {
                continue;
            }
            e.insert(target);
        }
    }
    edges
}

/// Strongly connected components of more than one node (Tarjan), each sorted.
fn cycles(edges: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> Vec<Vec<ModPath>> {
    struct T<'a> {
        edges: &'a BTreeMap<ModPath, BTreeSet<ModPath>>,
        index: BTreeMap<&'a ModPath, usize>,
        low: BTreeMap<&'a ModPath, usize>,
        stack: Vec<&'a ModPath>,
        on: BTreeSet<&'a ModPath>,
        next: usize,
        out: Vec<Vec<ModPath>>,
    }
    fn visit<'a>(t: &mut T<'a>, v: &'a ModPath) {
        t.index.insert(v, t.next);
        t.low.insert(v, t.next);
        t.next += 1;
        t.stack.push(v);
        t.on.insert(v);
        if let Some(ws) = t.edges.get(v) {
            for w in ws {
                let Some((w, _)) = t.edges.get_key_value(w) else {
                    continue;
                };
                if !t.index.contains_key(w) {
                    visit(t, w);
                    let lw = t.low[w];
                    let lv = t.low[v];
                    t.low.insert(v, lv.min(lw));
                } else if t.on.contains(w) {
                    let iw = t.index[w];
                    let lv = t.low[v];
                    t.low.insert(v, lv.min(iw));
                }
            }
        }
        if t.low[v] == t.index[v] {
            let mut comp = Vec::new();
            while let Some(w) = t.stack.pop() {
                t.on.remove(w);
                comp.push(w.clone());
                if w == v {
                    break;
                }
            }
            if comp.len() > 1 {
                comp.sort();
                t.out.push(comp);
            }
        }
    }
    let mut t = T {
        edges,
        index: BTreeMap::new(),
        low: BTreeMap::new(),
        stack: Vec::new(),
        on: BTreeSet::new(),
        next: 0,
        out: Vec::new(),
    };
    for v in edges.keys() {
        if !t.index.contains_key(v) {
            visit(&mut t, v);
        }
    }
    t.out
}

/// The graph collapsed to the first `depth` segments (1: top-level modules).
fn collapsed(
    edges: &BTreeMap<ModPath, BTreeSet<ModPath>>,
    depth: usize,
) -> BTreeMap<ModPath, BTreeSet<ModPath>> {
    let mut out: BTreeMap<ModPath, BTreeSet<ModPath>> = BTreeMap::new();
    for (a, bs) in edges {
        let ka: ModPath = a.iter().take(depth).cloned().collect();
        let entry = out.entry(ka.clone()).or_default();
        for b in bs {
            let kb: ModPath = b.iter().take(depth).cloned().collect();
            if kb != ka && !ka.is_empty() && !kb.is_empty() {
                entry.insert(kb);
            }
        }
    }
    out
}

fn describe(cycle: &[ModPath], edges: &BTreeMap<ModPath, BTreeSet<ModPath>>) -> String {
    let name = |m: &ModPath| {
        if m.is_empty() {
            "crate root".to_string()
        } else {
            m.join("::")
        }
    };
    let mut lines = vec![format!(
        "cycle: {}",
        cycle.iter().map(name).collect::<Vec<_>>().join(", ")
    )];
    for a in cycle {
        for b in edges.get(a).into_iter().flatten() {
            if cycle.contains(b) {
                lines.push(format!("    {} -> {}", name(a), name(b)));
            }
        }
    }
    lines.join("\n")
}

fn crate_sources() -> Vec<(ModPath, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files
        .into_iter()
        .filter(|p| !p.ends_with("main.rs"))
        .filter_map(|p| {
            let rel = p.strip_prefix(&src).ok()?.to_path_buf();
            let text = std::fs::read_to_string(&p).ok()?;
            Some((module_of(&rel), text))
        })
        .collect()
}

#[test]
fn no_two_files_depend_on_each_other() {
    let sources = crate_sources();
    assert!(
        sources.len() > 50,
        "src/ has too few files: {}",
        sources.len()
    );
    let edges = graph(&sources);
    let found: Vec<String> = cycles(&edges).iter().map(|c| describe(c, &edges)).collect();
    assert!(
        found.is_empty(),
        "import cycles between files:\n{}",
        found.join("\n")
    );
}

#[test]
fn no_two_top_level_modules_depend_on_each_other() {
    let edges = collapsed(&graph(&crate_sources()), 1);
    let found: Vec<String> = cycles(&edges).iter().map(|c| describe(c, &edges)).collect();
    assert!(
        found.is_empty(),
        "import cycles between modules:\n{}",
        found.join("\n")
    );
}

/// The checker finds what it is for, or the two tests above could never fail.
#[test]
fn the_import_checker_sees_loops_through_every_kind_of_path() {
    let m = |p: &str| -> ModPath {
        if p.is_empty() {
            Vec::new()
        } else {
            p.split("::").map(String::from).collect()
        }
    };
    let check = |files: &[(&str, &str)]| -> Vec<Vec<ModPath>> {
        let sources: Vec<(ModPath, String)> =
            files.iter().map(|(p, s)| (m(p), s.to_string())).collect();
        cycles(&graph(&sources))
    };
    // Two files naming each other through `crate::` and a grouped import.
    assert_eq!(
        check(&[
            ("", "pub mod a; pub mod b;"),
            ("a", "use crate::{b::Thing, geometry};"),
            ("b", "fn f() { crate::a::g(); }"),
        ])
        .len(),
        1
    );
    // A loop of three through `super::`.
    assert_eq!(
        check(&[
            ("x", "pub mod p; pub mod q; pub mod r;"),
            ("x::p", "use super::q::Q;"),
            ("x::q", "use super::r::{self, R};"),
            ("x::r", "fn f() -> super::p::P { todo!() }"),
        ])
        .len(),
        1
    );
    // A parent that calls its child, and the child that uses the parent's type: a loop.
    assert_eq!(
        check(&[
            (
                "m",
                "mod child; fn f() { child::run(); } pub struct Params;"
            ),
            ("m::child", "use super::Params;"),
        ])
        .len(),
        1
    );
    // The same parent only re-exporting its child (a facade), mentions in comments and strings,
    // and test modules: no loop.
    assert!(
        check(&[
            (
                "m",
                "mod child; pub use child::run; pub struct Params; // crate::n::x\n"
            ),
            (
                "m::child",
                "use super::Params; fn g() { let _ = \"crate::n::x\"; }"
            ),
            (
                "n",
                "pub fn x() {}\n#[cfg(test)]\nmod tests { use crate::m::Params; }"
            ),
        ])
        .is_empty()
    );
    // Collapsed to top-level modules, files that never loop can still make modules loop.
    let sources: Vec<(ModPath, String)> = [
        ("config", "use crate::motion::explore::ExploreParams;"),
        ("motion", "pub mod explore; pub mod cmu;"),
        ("motion::explore", "pub struct ExploreParams;"),
        ("motion::cmu", "use crate::config::MotionSection;"),
    ]
    .iter()
    .map(|(p, s)| (m(p), s.to_string()))
    .collect();
    let edges = graph(&sources);
    assert!(cycles(&edges).is_empty());
    assert_eq!(cycles(&collapsed(&edges, 1)).len(), 1);
}
