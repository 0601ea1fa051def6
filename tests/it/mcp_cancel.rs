//! Issue #6 item 7 over real MCP stdio with the binary (`serve --sim --realtime 1`, so a drive takes
//! wall time): a cancelled `drive_to` stops the robot (a waypoint at its pose) and the server keeps
//! serving; closing stdin mid-drive leaves, as the last Pose2D of the `--trace` file, a waypoint at
//! the robot's current pose; a drive reports progress to a client that records it (monotone, at
//! most one notification per `[budget] progress_interval_s`).

use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::common::*;
use embodied_nav_mcp::eval::client::SpawnedServer;
use rmcp::model::{
    CallToolRequest, CallToolRequestParams, ClientRequest, ProgressNotificationParam, ServerResult,
};
use rmcp::service::{NotificationContext, Peer, PeerRequestOptions};
use rmcp::{ClientHandler, RoleClient, ServiceExt};
use serde_json::{Value, json};

/// A served apartment in real time with no think time, tracing to a fresh file.
async fn serve(tag: &str) -> (SpawnedServer, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(format!("mcp_cancel_{tag}_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let cfg = dir.join("config.toml");
    std::fs::write(
        &cfg,
        "[budget]\nthink_time_s = 0.0\n[output]\nattach_images = false\n",
    )
    .expect("config");
    let trace = dir.join("trace.jsonl");
    let s = serve_sim(
        "flat.json",
        &[
            "--realtime",
            "1",
            "--config",
            cfg.to_str().expect("utf-8 path"),
            "--trace",
            trace.to_str().expect("utf-8 path"),
        ],
    )
    .await;
    (s, trace)
}

/// The farthest measured chair the camera sees.
async fn far_target(peer: &Peer<RoleClient>) -> String {
    let mut p = CallToolRequestParams::new("ground");
    if let Value::Object(m) = json!({"phrase": "chair"}) {
        p = p.with_arguments(m);
    }
    let r = peer.call_tool(p).await.expect("ground");
    assert!(!is_error(&r), "{r:?}");
    let v = structured(&r);
    v["candidates"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|c| c["measured"] == true)
        .max_by(|a, b| {
            a["range_m"]
                .as_f64()
                .unwrap_or(0.0)
                .total_cmp(&b["range_m"].as_f64().unwrap_or(0.0))
        })
        .and_then(|c| c["handle"].as_str())
        .expect("a measured chair")
        .to_string()
}

fn drive_request(handle: &str) -> ClientRequest {
    let mut p = CallToolRequestParams::new("drive_to");
    if let Value::Object(m) = json!({ "handle": handle }) {
        p = p.with_arguments(m);
    }
    ClientRequest::CallToolRequest(CallToolRequest::new(p))
}

/// The trace's events of one kind, in order.
fn events(trace: &std::path::Path, kind: &str) -> Vec<Value> {
    std::fs::read_to_string(trace)
        .expect("trace file")
        .lines()
        .filter_map(|l| serde_json::from_str::<Value>(l).ok())
        .filter(|e| e["kind"] == kind)
        .collect()
}

/// The last odometry pose the trace recorded (x, y).
fn last_odometry(trace: &std::path::Path) -> (f64, f64) {
    let e = events(trace, "frame")
        .into_iter()
        .rev()
        .find(|e| e["body"]["type"] == "odometry")
        .expect("odometry in the trace");
    let p = &e["body"]["pose"];
    (p[0].as_f64().expect("x"), p[1].as_f64().expect("y"))
}

fn last_pose2d(trace: &std::path::Path) -> (f64, f64) {
    let e = events(trace, "pose2d").pop().expect("a pose2d");
    (
        e["body"]["x"].as_f64().expect("x"),
        e["body"]["y"].as_f64().expect("y"),
    )
}

#[test]
fn a_cancelled_drive_stops_the_robot_and_the_server_keeps_serving() {
    runtime().block_on(async {
        let (s, trace) = serve("cancel").await;
        let target = far_target(&s.client).await;
        let handle = s
            .client
            .send_cancellable_request(drive_request(&target), PeerRequestOptions::no_options())
            .await
            .expect("drive_to sent");
        tokio::time::sleep(Duration::from_millis(1500)).await;
        handle
            .cancel(Some("test".into()))
            .await
            .expect("cancel sent");
        // The drive notices within a poll; then the server serves the next call.
        tokio::time::sleep(Duration::from_millis(500)).await;
        let sent = events(&trace, "pose2d");
        assert!(sent.len() >= 2, "a drive waypoint and a hold: {sent:?}");
        let hold = last_pose2d(&trace);
        let again = s
            .call("ground", json!({"phrase": "table"}))
            .await
            .expect("ground after the cancel");
        assert!(!is_error(&again), "{again:?}");
        tokio::time::sleep(Duration::from_millis(1000)).await;
        let _ = s.call("ground", json!({"phrase": "sofa"})).await;
        s.shutdown().await.ok();
        // The hold was a waypoint where the robot was; it stayed there afterwards.
        let (x, y) = last_odometry(&trace);
        let d = (x - hold.0).hypot(y - hold.1);
        assert!(d < 0.5, "robot at ({x}, {y}) vs hold {hold:?}: {d} m");
        let first = &sent[0]["body"];
        let to_target =
            (first["x"].as_f64().unwrap_or(0.0) - x).hypot(first["y"].as_f64().unwrap_or(0.0) - y);
        assert!(
            to_target > 0.5,
            "the robot did not simply arrive ({to_target} m)"
        );
    });
}

#[test]
fn closing_stdin_mid_drive_leaves_the_robot_holding_position() {
    runtime().block_on(async {
        let (s, trace) = serve("eof").await;
        let target = far_target(&s.client).await;
        let _pending = s
            .client
            .send_cancellable_request(drive_request(&target), PeerRequestOptions::no_options())
            .await
            .expect("drive_to sent");
        tokio::time::sleep(Duration::from_millis(1500)).await;
        let status = s.shutdown().await.expect("server exits");
        assert!(status.success(), "{status:?}");
        let sent = events(&trace, "pose2d");
        assert!(sent.len() >= 2, "{sent:?}");
        let (hx, hy) = last_pose2d(&trace);
        let (x, y) = last_odometry(&trace);
        assert!(
            (x - hx).hypot(y - hy) < 0.05,
            "last pose2d ({hx}, {hy}) vs robot ({x}, {y})"
        );
        // The drive was interrupted: the waypoint it was heading for (the last one before the
        // holds; a drive may send legs) lies away from where the robot was held.
        let xy = |e: &Value| {
            (
                e["body"]["x"].as_f64().unwrap_or(0.0),
                e["body"]["y"].as_f64().unwrap_or(0.0),
            )
        };
        let heading_for = sent
            .iter()
            .rev()
            .map(xy)
            .find(|p| (p.0 - hx).hypot(p.1 - hy) > 1e-6)
            .expect("a drive waypoint before the hold");
        let short_by = (heading_for.0 - hx).hypot(heading_for.1 - hy);
        assert!(
            short_by > 0.1,
            "the robot was held short of its waypoint ({short_by} m): {sent:?}"
        );
    });
}

/// A client that records the progress notifications it receives, with their arrival times.
#[derive(Clone, Default)]
struct ProgressRecorder {
    seen: Arc<Mutex<Vec<(Instant, ProgressNotificationParam)>>>,
}

impl ClientHandler for ProgressRecorder {
    async fn on_progress(
        &self,
        params: ProgressNotificationParam,
        _context: NotificationContext<RoleClient>,
    ) {
        self.seen
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push((Instant::now(), params));
    }
}

#[test]
fn a_drive_reports_monotone_rate_limited_progress() {
    runtime().block_on(async {
        let dir = std::env::temp_dir().join(format!("mcp_cancel_progress_{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        let cfg = dir.join("config.toml");
        let interval_s = 0.5;
        std::fs::write(
            &cfg,
            format!(
                "[budget]\nthink_time_s = 0.0\nprogress_interval_s = {interval_s}\n[output]\nattach_images = false\n"
            ),
        )
        .expect("config");
        let mut child = tokio::process::Command::new(binary())
            .args(["serve", "--sim", &fixture("flat.json"), "--realtime", "1"])
            .args(["--config", cfg.to_str().expect("utf-8 path")])
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .kill_on_drop(true)
            .spawn()
            .expect("server launches");
        let stdout = child.stdout.take().expect("stdout");
        let stdin = child.stdin.take().expect("stdin");
        let recorder = ProgressRecorder::default();
        let client = recorder
            .clone()
            .serve((stdout, stdin))
            .await
            .expect("MCP initialisation");
        let target = far_target(&client).await;
        // rmcp gives every request a progress token; the server reports against it.
        let started = Instant::now();
        let handle = client
            .send_cancellable_request(drive_request(&target), PeerRequestOptions::no_options())
            .await
            .expect("drive_to sent");
        let token = handle.progress_token.clone();
        let reply = handle.await_response().await.expect("drive_to answers");
        let elapsed_s = started.elapsed().as_secs_f64();
        let ServerResult::CallToolResult(r) = reply else {
            panic!("not a tool result: {reply:?}");
        };
        assert!(!is_error(&r), "{r:?}");
        client.cancel().await.ok();
        let _ = child.wait().await;
        let seen = recorder.seen.lock().unwrap_or_else(|p| p.into_inner()).clone();
        let ours: Vec<&(Instant, ProgressNotificationParam)> =
            seen.iter().filter(|(_, p)| p.progress_token == token).collect();
        assert!(
            ours.len() >= 2,
            "a drive of {elapsed_s:.1} s reported {} progress notifications",
            ours.len()
        );
        for w in ours.windows(2) {
            let ((t0, a), (t1, b)) = (w[0], w[1]);
            assert!(b.progress > a.progress, "progress went {} -> {}", a.progress, b.progress);
            // Rate limited at the server; allow the pipe's jitter on arrival.
            let gap_s = t1.duration_since(*t0).as_secs_f64();
            assert!(gap_s > 0.5 * interval_s, "notifications {gap_s:.3} s apart");
        }
        for (_, p) in &ours {
            assert!(p.total.is_none_or(|t| t >= p.progress), "{p:?}");
            assert!(p.message.as_ref().is_some_and(|m| !m.is_empty()), "{p:?}");
        }
        assert!(
            ours.len() as f64 <= elapsed_s / interval_s + 2.0,
            "{} notifications in {elapsed_s:.1} s",
            ours.len()
        );
    });
}
