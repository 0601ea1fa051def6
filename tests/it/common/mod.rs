//! Shared helpers for the MCP integration tests: launch the real binary, call tools, read results.
#![allow(dead_code)]

use std::path::PathBuf;

use embodied_nav_mcp::eval::client::SpawnedServer;
use embodied_nav_mcp::geometry::{OrientedBox, Vec3};
use serde_json::Value;

pub fn binary() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_embodied-nav-mcp"))
}

pub fn fixture(name: &str) -> String {
    format!("{}/fixtures/scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

pub fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("tokio runtime")
}

/// `serve --sim SCENE` plus extra arguments. Protocol tests charge no think time (`--think-time 0`)
/// unless they pass their own; `tests/it/motion_tools.rs` tests the think time itself.
pub async fn serve_sim(scene: &str, extra: &[&str]) -> SpawnedServer {
    let mut args: Vec<String> = vec!["serve".into(), "--sim".into(), fixture(scene)];
    args.extend(extra.iter().map(|s| s.to_string()));
    if !extra.contains(&"--think-time") {
        args.extend(["--think-time".to_string(), "0".to_string()]);
    }
    SpawnedServer::launch(&binary(), &args)
        .await
        .expect("server launches")
}

/// The structured content of a result.
pub fn structured(r: &rmcp::model::CallToolResult) -> Value {
    r.structured_content.clone().unwrap_or(Value::Null)
}

pub fn is_error(r: &rmcp::model::CallToolResult) -> bool {
    r.is_error == Some(true)
}

/// The refusal code of an isError result.
pub fn code(r: &rmcp::model::CallToolResult) -> String {
    structured(r)["code"].as_str().unwrap_or("").to_string()
}

/// A box from a result's `box` field.
pub fn box_of(v: &Value) -> Option<OrientedBox> {
    let c = v["centre"].as_array()?;
    let s = v["size"].as_array()?;
    let f = |a: &Vec<Value>, i: usize| a.get(i).and_then(Value::as_f64).unwrap_or(0.0);
    Some(OrientedBox::new(
        Vec3::new(f(c, 0), f(c, 1), f(c, 2)),
        Vec3::new(f(s, 0), f(s, 1), f(s, 2)),
        v["yaw_deg"].as_f64()?.to_radians(),
    ))
}

/// Handles of a ground result's candidates whose label ends with `head`, measured first.
pub fn candidates(r: &Value, head: &str) -> Vec<String> {
    let mut c: Vec<(bool, String)> = r["candidates"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter(|c| c["label"].as_str().is_some_and(|l| l.ends_with(head)))
                .map(|c| {
                    (
                        c["measured"].as_bool().unwrap_or(false),
                        c["handle"].as_str().unwrap_or("").to_string(),
                    )
                })
                .collect()
        })
        .unwrap_or_default();
    c.sort_by_key(|(m, _)| !*m);
    c.into_iter().map(|(_, h)| h).collect()
}
