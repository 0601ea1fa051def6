//! `embodied-nav-mcp schemas`: every tool's input and output schema as files, `schemas/tools/<name>.input.json`
//! and `.output.json`, generated from the types (a test fails when the committed files are stale).

use std::path::Path;

use super::tools;

/// The files, as (relative path, pretty JSON) pairs, in a stable order.
pub fn files() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for t in tools::all() {
        let input = serde_json::Value::Object(t.input_schema.as_ref().clone());
        out.push((format!("tools/{}.input.json", t.name), pretty(&input)));
        if let Some(o) = &t.output_schema {
            out.push((
                format!("tools/{}.output.json", t.name),
                pretty(&serde_json::Value::Object(o.as_ref().clone())),
            ));
        }
    }
    out
}

fn pretty(v: &serde_json::Value) -> String {
    let mut s = serde_json::to_string_pretty(v).unwrap_or_default();
    s.push('\n');
    s
}

/// Write them under `dir`; returns how many.
pub fn write_all(dir: &Path) -> anyhow::Result<usize> {
    let files = files();
    for (rel, text) in &files {
        let p = dir.join(rel);
        if let Some(parent) = p.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::write(&p, text)?;
    }
    Ok(files.len())
}
