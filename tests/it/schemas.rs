//! ARCHITECTURE invariant 1 (no metric input) on the committed `schemas/` and on the live
//! `tools/list` of the binary, and the committed schemas' freshness. `UPDATE_SCHEMAS=1` rewrites the
//! committed files from the code.

use std::path::Path;

use crate::common::*;
use embodied_nav_mcp::handle::HANDLE_PATTERN;
use embodied_nav_mcp::mcp::schemas;
use serde_json::{Value, json};

/// Fields that carry handles (single or as arrays) and phrases.
const HANDLE_FIELDS: &[&str] = &["handle", "anchor", "a", "b"];
const HANDLE_LIST_FIELDS: &[&str] = &["candidates", "avoid", "handles"];
const PHRASE_FIELDS: &[&str] = &["phrase"];

/// Every violation of invariant 1 in one input schema.
fn violations(tool: &str, schema: &Value) -> Vec<String> {
    let mut out = Vec::new();
    fn walk(tool: &str, path: &str, v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Object(m) => {
                let types: Vec<&str> = match m.get("type") {
                    Some(Value::String(t)) => vec![t.as_str()],
                    Some(Value::Array(a)) => a.iter().filter_map(Value::as_str).collect(),
                    _ => vec![],
                };
                if types.iter().any(|t| *t == "number" || *t == "integer") {
                    out.push(format!("{tool}{path}: a numeric type"));
                }
                if types.contains(&"object")
                    && m.get("additionalProperties") != Some(&Value::Bool(false))
                {
                    out.push(format!(
                        "{tool}{path}: an object without additionalProperties: false"
                    ));
                }
                if types.contains(&"string")
                    && !m.contains_key("maxLength")
                    && !m.contains_key("enum")
                    && !m.contains_key("const")
                {
                    out.push(format!("{tool}{path}: a string without maxLength"));
                }
                for (k, child) in m {
                    walk(tool, &format!("{path}/{k}"), child, out);
                }
            }
            Value::Array(a) => {
                for (i, child) in a.iter().enumerate() {
                    walk(tool, &format!("{path}/{i}"), child, out);
                }
            }
            _ => {}
        }
    }
    walk(tool, "", schema, &mut out);
    let props = schema
        .get("properties")
        .and_then(Value::as_object)
        .cloned()
        .unwrap_or_default();
    for (name, p) in &props {
        let pattern_ok =
            |s: &Value| s.get("pattern").and_then(Value::as_str) == Some(HANDLE_PATTERN);
        if HANDLE_FIELDS.contains(&name.as_str()) && !pattern_ok(p) {
            out.push(format!(
                "{tool}.{name}: a handle without the pattern {HANDLE_PATTERN}"
            ));
        }
        if HANDLE_LIST_FIELDS.contains(&name.as_str()) && !p.get("items").is_some_and(pattern_ok) {
            out.push(format!("{tool}.{name}: handle items without the pattern"));
        }
        if PHRASE_FIELDS.contains(&name.as_str()) && p.get("maxLength").is_none() {
            out.push(format!("{tool}.{name}: a phrase without maxLength"));
        }
    }
    out
}

#[test]
fn the_checker_catches_each_kind_of_violation() {
    let bad = json!({"type": "object", "properties": {
        "x": {"type": "number"},
        "handle": {"type": "string", "maxLength": 9},
        "phrase": {"type": "string"},
        "inner": {"type": "object", "properties": {}},
    }});
    let v = violations("t", &bad);
    assert!(v.iter().any(|m| m.contains("numeric")), "{v:?}");
    assert!(
        v.iter().any(|m| m.contains("additionalProperties")),
        "{v:?}"
    );
    assert!(v.iter().any(|m| m.contains("without the pattern")), "{v:?}");
    assert!(
        v.iter().any(|m| m.contains("phrase without maxLength")),
        "{v:?}"
    );
    let good = json!({"type": "object", "additionalProperties": false, "properties": {
        "handle": {"type": "string", "maxLength": 23, "pattern": HANDLE_PATTERN}}});
    assert!(violations("t", &good).is_empty());
}

#[test]
fn committed_schemas_are_fresh_and_have_no_metric_input() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("schemas");
    let update = std::env::var_os("UPDATE_SCHEMAS").is_some();
    let mut stale = Vec::new();
    let mut bad = Vec::new();
    for (rel, text) in schemas::files() {
        let p = dir.join(&rel);
        if update {
            if let Some(parent) = p.parent() {
                std::fs::create_dir_all(parent).expect("schemas dir");
            }
            std::fs::write(&p, &text).expect("write schema");
        }
        let on_disk = std::fs::read_to_string(&p).unwrap_or_default();
        if on_disk != text {
            stale.push(rel.clone());
        }
        if rel.ends_with(".input.json") {
            let v: Value = serde_json::from_str(&on_disk).unwrap_or(Value::Null);
            bad.extend(violations(&rel, &v));
        }
    }
    assert!(
        stale.is_empty(),
        "stale schemas (run `cargo run -- schemas` or UPDATE_SCHEMAS=1 cargo test --test it schemas::): {stale:?}"
    );
    assert!(
        bad.is_empty(),
        "invariant 1 broken in schemas/:\n{}",
        bad.join("\n")
    );
}

#[test]
fn live_tools_list_has_no_metric_input() {
    runtime().block_on(async {
        let s = serve_sim("flat.json", &[]).await;
        let tools = s.client.list_all_tools().await.expect("tools/list");
        let mut bad = Vec::new();
        for t in &tools {
            bad.extend(violations(
                &t.name,
                &Value::Object(t.input_schema.as_ref().clone()),
            ));
        }
        assert!(
            bad.is_empty(),
            "invariant 1 broken in tools/list:\n{}",
            bad.join("\n")
        );
        s.shutdown().await.ok();
    });
}
