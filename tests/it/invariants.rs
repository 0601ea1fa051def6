//! Architecture invariants that can be checked on the source tree (`../shared/ARCHITECTURE.md`).
//!
//! Invariant 6: the simulator is a platform, not the server's brain. `src/sim/` may use the shared
//! types (`geometry`, `contract`, `config`) and the platform edge (`platform`: the ROS 2 node and
//! the recorder of `sim ros`), never `world`, `motion`, `perception`, `nav`, `mcp` or `eval`; and
//! nothing outside `src/sim/` names the simulator except `src/main.rs` and `src/eval/`.
//!
//! Issue #15: the backends (`src/platform/`: ROS 2, record, replay) are an edge under the core:
//! they turn messages into `contract` values and back, and know nothing of what the server
//! believes or decides (never `world`, `motion`, `perception`, `nav`, `mcp`, `eval` or `sim`).
//!
//! Issue #14: the navigation core knows nothing of MCP. The core (`src/nav/`, `src/motion/`,
//! `src/perception/`, `src/world/`, and the shared `contract`, `geometry`, `handle`, `config`)
//! never names `crate::mcp` or `rmcp`; `src/eval/` (the platform wiring, the agents, the runner)
//! holds the core, naming of `mcp` at most its wire types, never its internals. And settings come
//! from one place: nothing under `src/` but `src/config.rs` reads the environment.

use std::path::{Path, PathBuf};

/// Crate modules that `src/sim/` must never name.
const FORBIDDEN_IN_SIM: &[&str] = &["world", "motion", "perception", "nav", "mcp", "eval"];

/// Crate modules that `src/platform/` must never name.
const FORBIDDEN_IN_PLATFORM: &[&str] =
    &["world", "motion", "perception", "nav", "mcp", "eval", "sim"];

/// Every `.rs` file under `dir` (also used by `imports.rs`).
pub(crate) fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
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
    violations_of(files, FORBIDDEN_IN_SIM)
}

fn violations_of(files: &[(PathBuf, String)], forbidden: &'static [&'static str]) -> Vec<String> {
    files
        .iter()
        .flat_map(|(p, s)| {
            crate_modules_named(s)
                .into_iter()
                .filter(|m| forbidden.contains(&m.as_str()))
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
fn sim_names_only_the_shared_types_and_the_platform_edge() {
    let mut files = Vec::new();
    rust_files(&src_dir().join("sim"), &mut files);
    assert!(!files.is_empty(), "src/sim/ has no Rust files?");
    let v = violations_in_sim(&read_all(files));
    assert!(v.is_empty(), "invariant 6 broken:\n{}", v.join("\n"));
}

#[test]
fn the_platform_backends_know_nothing_of_the_core() {
    let mut files = Vec::new();
    rust_files(&src_dir().join("platform"), &mut files);
    assert!(!files.is_empty(), "src/platform/ has no Rust files?");
    let v = violations_of(&read_all(files), FORBIDDEN_IN_PLATFORM);
    assert!(v.is_empty(), "{v:#?}");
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

/// The parts of `mcp/` a client of the server may name: the wire types of its tools.
const MCP_WIRE_MODULES: &[&str] = &["results", "args", "tools", "schemas"];

/// Modules under `crate::mcp` that `src` names (`crate::mcp::m`, grouped `crate::mcp::{a, m}`);
/// the whole module (`use crate::mcp;`, `crate::{mcp, ...}`) is named as `*`.
fn mcp_modules_named(src: &str) -> Vec<String> {
    let code: String = code_only(src)
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ");
    let code = code.replace(":: ", "::").replace(" ::", "::");
    let mut named = Vec::new();
    for root in ["crate::mcp", "embodied_nav_mcp::mcp"] {
        let mut rest = code.as_str();
        while let Some(i) = rest.find(root) {
            let before = rest[..i].chars().last();
            rest = &rest[i + root.len()..];
            if before.is_some_and(|c| c.is_alphanumeric() || c == '_')
                || rest.starts_with(|c: char| c.is_alphanumeric() || c == '_')
            {
                continue;
            }
            let Some(tail) = rest.strip_prefix("::") else {
                named.push("*".to_string());
                continue;
            };
            let items: Vec<String> = match tail.strip_prefix('{') {
                Some(group) => {
                    let end = group.find('}').unwrap_or(group.len());
                    group[..end].split(',').map(str::to_string).collect()
                }
                None => vec![tail.to_string()],
            };
            for item in items {
                let head: String = item
                    .trim()
                    .chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect();
                named.push(if head.is_empty() { "*".into() } else { head });
            }
        }
    }
    // `crate::{mcp, ...}`: the grouped form of the crate-level checker.
    if crate_modules_named(src).iter().any(|m| m == "mcp") && !code_only(src).contains("mcp::") {
        named.push("*".to_string());
    }
    named
}

/// Whether `src` names the MCP SDK (`rmcp::...` or `use rmcp`).
fn names_rmcp(src: &str) -> bool {
    let code = code_only(src);
    let mut rest = code.as_str();
    while let Some(i) = rest.find("rmcp") {
        let before = rest[..i].chars().last();
        let after = rest[i + 4..].chars().next();
        rest = &rest[i + 4..];
        let ident = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
        if !ident(before) && !ident(after) {
            return true;
        }
    }
    false
}

/// The navigation core and the shared layers under it: none of them knows of MCP.
fn core_files() -> Vec<PathBuf> {
    let src = src_dir();
    let mut files = Vec::new();
    for dir in [
        "nav",
        "motion",
        "perception",
        "world",
        "contract",
        "geometry",
    ] {
        let before = files.len();
        rust_files(&src.join(dir), &mut files);
        assert!(files.len() > before, "src/{dir}/ has no Rust files?");
    }
    files.push(src.join("handle.rs"));
    files.push(src.join("config.rs"));
    files
}

fn violations_core_names_mcp(files: &[(PathBuf, String)]) -> Vec<String> {
    files
        .iter()
        .flat_map(|(p, s)| {
            let mut v = Vec::new();
            if crate_modules_named(s).iter().any(|m| m == "mcp") {
                v.push(format!("{} names crate::mcp", p.display()));
            }
            if names_rmcp(s) {
                v.push(format!("{} names rmcp", p.display()));
            }
            v
        })
        .collect()
}

fn violations_eval_names_mcp_internals(files: &[(PathBuf, String)]) -> Vec<String> {
    files
        .iter()
        .flat_map(|(p, s)| {
            mcp_modules_named(s)
                .into_iter()
                .filter(|m| !MCP_WIRE_MODULES.contains(&m.as_str()))
                .map(move |m| format!("{} names crate::mcp::{m}", p.display()))
        })
        .collect()
}

#[test]
fn the_navigation_core_knows_nothing_of_mcp() {
    let v = violations_core_names_mcp(&read_all(core_files()));
    assert!(v.is_empty(), "the core names MCP:\n{}", v.join("\n"));
}

#[test]
fn eval_holds_the_core_not_mcp_internals() {
    let mut files = Vec::new();
    rust_files(&src_dir().join("eval"), &mut files);
    assert!(!files.is_empty(), "src/eval/ has no Rust files?");
    let v = violations_eval_names_mcp_internals(&read_all(files));
    assert!(v.is_empty(), "eval names mcp internals:\n{}", v.join("\n"));
}

#[test]
fn the_session_lives_in_the_core_not_in_mcp() {
    let src = src_dir();
    assert!(
        !src.join("mcp/session").exists() && !src.join("mcp/session.rs").exists(),
        "src/mcp/session is back: the work behind the tools belongs to the navigation core"
    );
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let v: Vec<String> = read_all(files)
        .iter()
        .filter(|(_, s)| mcp_modules_named(s).iter().any(|m| m == "session"))
        .map(|(p, _)| format!("{} names crate::mcp::session", p.display()))
        .collect();
    assert!(v.is_empty(), "{}", v.join("\n"));
}

/// Byte ranges of `code` inside items marked `#[cfg(test)]` (the attribute to the end of the
/// item's braces, or of its `;` for a one-line item).
fn test_only_ranges(code: &str) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut from = 0;
    while let Some(i) = code[from..].find("#[cfg(test)]") {
        let start = from + i;
        let after = start + "#[cfg(test)]".len();
        let brace = code[after..].find('{').map(|j| after + j);
        let semi = code[after..].find(';').map(|j| after + j);
        let end = match (brace, semi) {
            (Some(b), Some(s)) if s < b => s + 1,
            (Some(b), _) => {
                let mut depth = 0usize;
                let mut end = code.len();
                for (k, c) in code[b..].char_indices() {
                    match c {
                        '{' => depth += 1,
                        '}' => {
                            depth -= 1;
                            if depth == 0 {
                                end = b + k + 1;
                                break;
                            }
                        }
                        _ => {}
                    }
                }
                end
            }
            (None, Some(s)) => s + 1,
            (None, None) => code.len(),
        };
        out.push((start, end));
        from = end.max(after);
    }
    out
}

/// Where `src` reads the environment: `std::env::var`, `var_os`, `vars` (any path to them), and
/// compile-time `env!`/`option_env!` of anything but the package's own metadata, except
/// `env!("CARGO_MANIFEST_DIR")` inside `#[cfg(test)]` items.
fn environment_reads(src: &str) -> Vec<String> {
    let code = code_only(src);
    let tests = test_only_ranges(&code);
    let in_test = |i: usize| tests.iter().any(|&(a, b)| a <= i && i < b);
    let ident = |c: Option<char>| c.is_some_and(|c| c.is_alphanumeric() || c == '_');
    let mut found = Vec::new();
    for word in ["var", "var_os", "vars", "vars_os"] {
        let mut from = 0;
        while let Some(i) = code[from..].find(word) {
            let at = from + i;
            from = at + word.len();
            let before = code[..at].chars().last();
            let after = code[from..].trim_start().chars().next();
            if ident(before) || ident(code[from..].chars().next()) {
                continue;
            }
            // A call: through `env::` (any path to it), or of an imported `var_os(` / `vars(`
            // (an imported plain `var(` only where the file imports `env::var`).
            if after != Some('(') || code[..at].trim_end().ends_with('.') {
                continue;
            }
            let through_env = code[..at].trim_end().ends_with("env::");
            let imported = word != "var" || code.contains("env::var;");
            // A unit test may read the test harness's variables (`EMBODIED_NAV_ROS_PYTHON`, the
            // shared models' folder): they locate test peers and files, they set nothing.
            if (through_env || imported) && !in_test(at) {
                found.push(format!("env::{word}"));
            }
        }
    }
    for mac in ["env!(", "option_env!("] {
        let mut from = 0;
        while let Some(i) = code[from..].find(mac) {
            let at = from + i;
            from = at + mac.len();
            if ident(code[..at].chars().last()) && mac == "env!(" {
                // `option_env!(` is counted by its own pass.
                continue;
            }
            let arg: String = code[from..]
                .trim_start()
                .trim_start_matches('"')
                .chars()
                .take_while(|c| *c != '"' && *c != ')')
                .collect();
            let package_metadata = arg.starts_with("CARGO_PKG_");
            let manifest_in_test = arg == "CARGO_MANIFEST_DIR" && in_test(at);
            if !package_metadata && !manifest_in_test {
                found.push(format!("{mac}\"{arg}\")"));
            }
        }
    }
    found
}

/// Issue #14 item 2: environment variables may fill a config field only in `src/config.rs`.
/// `#[cfg(test)]` code may read the harness's variables (where a test's peers and files are).
#[test]
fn only_config_reads_the_environment() {
    let src = src_dir();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    let v: Vec<String> = read_all(files)
        .iter()
        .filter(|(p, _)| *p != src.join("config.rs"))
        .flat_map(|(p, s)| {
            environment_reads(s)
                .into_iter()
                .map(move |r| format!("{} reads the environment: {r}", p.display()))
        })
        .collect();
    assert!(v.is_empty(), "{}", v.join("\n"));
}

#[test]
fn the_mcp_and_environment_checkers_catch_violations() {
    let f = |s: &str| vec![(PathBuf::from("x.rs"), s.to_string())];
    // The core may not name MCP, in any spelling.
    assert_eq!(
        violations_core_names_mcp(&f("use crate::mcp::results::BoxOut;")).len(),
        1
    );
    assert_eq!(
        violations_core_names_mcp(&f("use crate::{geometry::Pose, mcp::refusal::Refusal};")).len(),
        1
    );
    assert_eq!(
        violations_core_names_mcp(&f("use rmcp::model::CallToolResult;")).len(),
        1
    );
    assert_eq!(
        violations_core_names_mcp(&f("// rmcp and crate::mcp are mentioned in a comment")).len(),
        0
    );
    assert_eq!(
        violations_core_names_mcp(&f("use crate::nav::Navigator; let mcp_like = 1;")).len(),
        0
    );
    // eval may name mcp's wire types, never its internals.
    assert_eq!(
        violations_eval_names_mcp_internals(&f("use crate::mcp::results::GroundResult;")).len(),
        0
    );
    assert_eq!(
        violations_eval_names_mcp_internals(&f("use crate::mcp::session::Session;")).len(),
        1
    );
    assert_eq!(
        violations_eval_names_mcp_internals(&f("use crate::mcp::{results::X, server::NavServer};"))
            .len(),
        1
    );
    assert_eq!(
        violations_eval_names_mcp_internals(&f("use crate::{config, mcp};")).len(),
        1
    );
    assert_eq!(
        violations_eval_names_mcp_internals(&f("use embodied_nav_mcp::nav::Navigator;")).len(),
        0
    );
    // Environment reads.
    assert_eq!(
        environment_reads("let k = std::env::var(\"KEY\");").len(),
        1
    );
    assert_eq!(environment_reads("let k = env::var_os(name);").len(), 1);
    assert_eq!(
        environment_reads("use std::env::var_os;\nlet k = var_os(name);").len(),
        1
    );
    assert_eq!(
        environment_reads("for (k, v) in std::env::vars() {}").len(),
        1
    );
    assert_eq!(
        environment_reads("let v = env!(\"CARGO_PKG_VERSION\");").len(),
        0
    );
    assert_eq!(
        environment_reads("let d = env!(\"CARGO_MANIFEST_DIR\");").len(),
        1
    );
    assert_eq!(
        environment_reads(
            "fn f() {}\n#[cfg(test)]\nmod tests {\n fn g() { let d = env!(\"CARGO_MANIFEST_DIR\"); }\n}"
        )
        .len(),
        0
    );
    assert_eq!(
        environment_reads(
            "fn f() {}\n#[cfg(test)]\nmod tests {\n fn g() { let p = std::env::var(\"EMBODIED_NAV_ROS_PYTHON\"); }\n}"
        )
        .len(),
        0,
        "a unit test may find its peers through the harness's variables"
    );
    assert_eq!(
        environment_reads("fn f() { let p = std::env::var(\"X\"); }\n#[cfg(test)]\nmod tests {}")
            .len(),
        1,
        "but code outside the tests may not"
    );
    assert_eq!(environment_reads("let k = option_env!(\"HOME\");").len(), 1);
    assert_eq!(
        environment_reads("let v = self.var(1); let w = config.vars;").len(),
        0
    );
    assert_eq!(environment_reads("// std::env::var in a comment").len(), 0);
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
