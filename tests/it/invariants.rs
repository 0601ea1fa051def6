//! Architecture invariants that can be checked on the source tree (`../shared/ARCHITECTURE.md`).
//!
//! Invariant 6: the simulator is a platform, not the server's brain. `src/sim/` may use only
//! `geometry` and `contract` of this crate (never `world`, `motion`, `perception` or `mcp`), and
//! nothing outside `src/sim/` names the simulator except `src/main.rs` and `src/eval/`.

use std::path::{Path, PathBuf};

/// Crate modules that `src/sim/` must never name.
const FORBIDDEN_IN_SIM: &[&str] = &["world", "motion", "perception", "mcp"];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

/// Strip `//` comments so a doc line that *mentions* a module does not count as using it.
fn code_only(src: &str) -> String {
    src.lines()
        .map(|l| match l.find("//") {
            Some(i) => &l[..i],
            None => l,
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Names of this crate's top-level modules that `src` refers to through a path rooted at the
/// crate: `crate::m`, `embodied_nav_mcp::m`, and grouped forms like `crate::{a, m::x}`.
fn crate_modules_named(src: &str) -> Vec<String> {
    let code: String = code_only(src)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let code = code.replace(":: ", "::").replace(" ::", "::");
    let mut named = Vec::new();
    for root in ["crate::", "embodied_nav_mcp::"] {
        let mut rest = code.as_str();
        while let Some(i) = rest.find(root) {
            // `super::crate::` cannot occur; make sure `crate::` is not the tail of an identifier.
            let before = rest[..i].chars().last();
            rest = &rest[i + root.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
                continue;
            }
            if let Some(group) = rest.strip_prefix('{') {
                // Top-level items of a grouped import, up to the matching brace.
                let mut depth = 1;
                let mut item = String::new();
                let mut top = Vec::new();
                for c in group.chars() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                break;
                            }
                        }
                        _ => {}
                    }
                    if depth == 1 && c == ',' {
                        top.push(std::mem::take(&mut item));
                    } else {
                        item.push(c);
                    }
                }
                top.push(item);
                for t in top {
                    let head: String = t
                        .trim()
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if !head.is_empty() {
                        named.push(head);
                    }
                }
            } else {
                let head: String = rest
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                named.push(head);
            }
        }
    }
    named
}

fn src_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("src")
}

fn violations_in_sim(files: &[(PathBuf, String)]) -> Vec<String> {
    files
        .iter()
        .flat_map(|(p, s)| {
            crate_modules_named(s)
                .into_iter()
                .filter(|m| FORBIDDEN_IN_SIM.contains(&m.as_str()))
                .map(move |m| format!("{} names crate::{m}", p.display()))
        })
        .collect()
}

fn violations_outside_sim(files: &[(PathBuf, String)]) -> Vec<String> {
    files
        .iter()
        .flat_map(|(p, s)| {
            crate_modules_named(s)
                .into_iter()
                .filter(|m| m == "sim")
                .map(move |_| format!("{} names the simulator (crate::sim)", p.display()))
        })
        .collect()
}

fn read_all(paths: Vec<PathBuf>) -> Vec<(PathBuf, String)> {
    paths
        .into_iter()
        .map(|p| {
            let s = std::fs::read_to_string(&p).unwrap_or_default();
            (p, s)
        })
        .collect()
}

#[test]
fn sim_names_only_geometry_and_contract() {
    let mut files = Vec::new();
    rust_files(&src_dir().join("sim"), &mut files);
    assert!(!files.is_empty(), "src/sim/ has no Rust files?");
    let v = violations_in_sim(&read_all(files));
    assert!(v.is_empty(), "invariant 6 broken:\n{}", v.join("\n"));
}

#[test]
fn nothing_outside_sim_main_and_eval_names_sim() {
    let src = src_dir();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let outside: Vec<PathBuf> = files
        .into_iter()
        .filter(|p| {
            !p.starts_with(src.join("sim"))
                && !p.starts_with(src.join("eval"))
                && *p != src.join("main.rs")
        })
        .collect();
    let v = violations_outside_sim(&read_all(outside));
    assert!(v.is_empty(), "invariant 6 broken:\n{}", v.join("\n"));
}

/// The checker itself must catch what it is for, or the two tests above could never fail.
#[test]
fn the_checker_catches_violations() {
    let f = |s: &str| vec![(PathBuf::from("x.rs"), s.to_string())];
    assert_eq!(
        violations_in_sim(&f("use crate::world::graph::Graph;")).len(),
        1
    );
    assert_eq!(
        violations_in_sim(&f("use crate::{geometry::Pose, motion::drive};")).len(),
        1
    );
    assert_eq!(
        violations_in_sim(&f("let x = crate :: perception :: lift(1);")).len(),
        1
    );
    assert_eq!(
        violations_in_sim(&f("use crate::{geometry::{Pose, Vec2}, contract};")).len(),
        0
    );
    assert_eq!(
        violations_in_sim(&f("// crate::mcp is mentioned in a comment")).len(),
        0
    );
    assert_eq!(
        violations_outside_sim(&f("use embodied_nav_mcp::sim::world::SimWorld;")).len(),
        1
    );
    assert_eq!(
        violations_outside_sim(&f("use crate::{contract, sim};")).len(),
        1
    );
    assert_eq!(
        violations_outside_sim(&f("use crate::simulation_free::x;")).len(),
        0
    );
}
