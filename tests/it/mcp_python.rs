//! Interoperability with the official Python MCP SDK (issue #4): runs `tests/python/sdk_flow.py`, which
//! launches the real binary with `serve --sim fixtures/scenes/flat.json` through the SDK's `stdio_client`
//! and `ClientSession`, runs the chair-closest-to-the-table flow of `tests/it/mcp_flow.rs` and checks the
//! published box against the scene's ground truth itself.
//!
//! The interpreter is named by `EMBODIED_NAV_PYTHON` (a venv's python with the pinned `mcp` installed;
//! `scripts/test.sh` makes one at `target/py-venv` and exports it). Unset: the test says so and skips.

use std::process::Command;
use std::time::Instant;

#[test]
fn the_official_python_sdk_runs_the_flow_and_the_published_box_matches_the_ground_truth() {
    let Some(python) = std::env::var_os("EMBODIED_NAV_PYTHON") else {
        eprintln!(
            "skipping mcp_python: EMBODIED_NAV_PYTHON is unset (scripts/test.sh sets it to a venv's python with `mcp`)"
        );
        return;
    };
    let root = env!("CARGO_MANIFEST_DIR");
    let script = format!("{root}/tests/python/sdk_flow.py");
    let scene = format!("{root}/fixtures/scenes/flat.json");
    let started = Instant::now();
    let out = Command::new(&python)
        .arg(&script)
        .arg(env!("CARGO_BIN_EXE_embodied-nav-mcp"))
        .arg(&scene)
        // Keep the server's own log quiet enough to read in a failure report.
        .env(
            "RUST_LOG",
            std::env::var("RUST_LOG").unwrap_or_else(|_| "warn".into()),
        )
        .output()
        .unwrap_or_else(|e| panic!("cannot run {python:?} {script}: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("{stdout}");
    assert!(
        out.status.success(),
        "sdk_flow.py failed ({}) after {:.1} s\n--- stdout ---\n{stdout}\n--- stderr ---\n{stderr}",
        out.status,
        started.elapsed().as_secs_f64()
    );
    // The script's own verdict line, so a script that exited 0 without running the flow cannot pass.
    assert!(
        stdout.lines().any(|l| l.starts_with("PASSED")),
        "no PASSED line\n{stdout}\n{stderr}"
    );
    assert!(
        stdout.contains("negotiated protocol version 20"),
        "no negotiated version\n{stdout}"
    );
}
