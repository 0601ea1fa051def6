//! `serve --record` and `serve --replay` through the real binary over MCP: a session on the
//! simulator is recorded, then the recording is served as a read-only platform. What the camera and
//! the lidar saw is what the replay grounds; motion refuses with `platform_read_only`.

use crate::common::*;
use embodied_nav_mcp::eval::client::SpawnedServer;
use serde_json::{Value, json};

fn measured_chairs(r: &Value) -> Vec<(String, Value)> {
    r["candidates"]
        .as_array()
        .into_iter()
        .flatten()
        .filter(|c| c["measured"] == json!(true) && c["label"] == json!("chair"))
        .map(|c| {
            (
                c["handle"].as_str().unwrap_or("").to_string(),
                c["box"].clone(),
            )
        })
        .collect()
}

#[test]
fn a_recorded_sim_session_replays_read_only_and_grounds_the_same_chairs() {
    let dir = std::env::temp_dir().join(format!("enm-mcp-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bag = dir.join("run.mcap");
    let bag_s = bag.to_string_lossy().to_string();
    runtime().block_on(async {
        let live = serve_sim("flat.json", &["--record", &bag_s, "--exact-vlm"]).await;
        let r = live
            .call("ground", json!({ "phrase": "chair" }))
            .await
            .expect("ground");
        assert!(!is_error(&r), "{r:?}");
        let live_chairs = measured_chairs(&structured(&r));
        assert!(!live_chairs.is_empty(), "{}", structured(&r));
        assert_eq!(live.shutdown().await.ok().map(|s| s.success()), Some(true));

        let args: Vec<String> = [
            "serve",
            "--replay",
            &bag_s,
            "--lockstep",
            "--exact-vlm",
            "--vlm-scene",
            &fixture("flat.json"),
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        let replay = SpawnedServer::launch(&binary(), &args)
            .await
            .expect("replay launches");
        let r = replay
            .call("ground", json!({ "phrase": "chair" }))
            .await
            .expect("ground");
        assert!(!is_error(&r), "{r:?}");
        let replayed = measured_chairs(&structured(&r));
        assert_eq!(
            replayed.len(),
            live_chairs.len(),
            "the same chairs: live {live_chairs:?}, replayed {replayed:?}"
        );
        for ((_, a), (_, b)) in live_chairs.iter().zip(&replayed) {
            let (a, b) = (box_of(a).expect("a box"), box_of(b).expect("a box"));
            assert!(
                (a.centre - b.centre).norm() < 0.05,
                "the same box: {a:?} vs {b:?}"
            );
        }
        let handle = &replayed[0].0;
        let r = replay
            .call("drive_to", json!({ "handle": handle }))
            .await
            .expect("drive_to");
        assert!(is_error(&r));
        assert_eq!(code(&r), "platform_read_only", "{r:?}");
        let r = replay
            .call("publish", json!({ "handles": [handle] }))
            .await
            .expect("publish");
        assert!(!is_error(&r), "publish works on a replay: {r:?}");
        let status = replay
            .read_json("nav://status")
            .await
            .expect("nav://status");
        assert_eq!(status["read_only"], json!(true), "{status}");
        let topics: Vec<&str> = status["topics"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|t| t["topic"].as_str())
            .collect();
        for want in ["/camera/image", "/registered_scan", "/state_estimation"] {
            assert!(topics.contains(&want), "{want} in {topics:?}");
        }
        replay.shutdown().await.ok();
    });
    std::fs::remove_dir_all(&dir).ok();
}
