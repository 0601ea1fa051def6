//! Bad input over MCP (issue #4): every case is an `isError` result with a stable code and a hint,
//! and the server keeps serving afterwards with nothing lost.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use crate::common::*;
use serde_json::json;

#[test]
fn bad_handles_phrases_and_arguments_are_refusals_and_the_server_keeps_serving() {
    runtime().block_on(async {
        let s = serve_sim("flat.json", &[]).await;
        // Something to keep: a record from a real ground.
        let chairs = s
            .call("ground", json!({"phrase": "chair"}))
            .await
            .expect("ground");
        assert!(!is_error(&chairs));
        let kept = candidates(&structured(&chairs), "chair");
        assert!(!kept.is_empty());
        let long = "x".repeat(201);
        let cases = [
            ("drive_to", json!({"handle": "obj_999"}), "unknown_handle"),
            ("drive_to", json!({"handle": "chair"}), "malformed_handle"),
            ("publish", json!({"handles": ["psg_1"]}), "unknown_handle"),
            (
                "nearest",
                json!({"candidates": kept.clone(), "anchor": "obj_77"}),
                "unknown_handle",
            ),
            ("ground", json!({"phrase": ""}), "empty_phrase"),
            ("ground", json!({"phrase": long}), "phrase_too_long"),
            ("ground", json!({"phrase": "a\u{1}b"}), "control_character"),
            (
                "ground",
                json!({"phrase": "chair", "x": 3}),
                "invalid_arguments",
            ),
            ("ground", json!({}), "invalid_arguments"),
            ("drive_to", json!({"handle": 3}), "invalid_arguments"),
            (
                "nearest",
                json!({"candidates": [1.5], "anchor": "obj_1"}),
                "invalid_arguments",
            ),
            (
                "publish",
                json!({"handles": kept.clone(), "mode": "sum"}),
                "invalid_arguments",
            ),
            ("explore", json!({"avoid": ["obj_999"]}), "unknown_handle"),
        ];
        for (tool, args, want) in cases {
            let r = s
                .call(tool, args.clone())
                .await
                .unwrap_or_else(|e| panic!("{tool} {args}: JSON-RPC error {e}"));
            assert!(is_error(&r), "{tool} {args} should refuse: {r:?}");
            assert_eq!(code(&r), want, "{tool} {args}: {r:?}");
            let hint = structured(&r)["hint"].as_str().unwrap_or("").to_string();
            assert!(!hint.is_empty(), "{tool} {args}: a hint");
        }
        let r = s
            .call("drive_to", json!({"handle": 3}))
            .await
            .expect("call");
        assert!(
            structured(&r)["hint"]
                .as_str()
                .is_some_and(|h| h.contains("Numbers are never accepted"))
        );
        // Nothing held was lost: the first record still resolves and publishes.
        let p = s
            .call("publish", json!({"handles": [kept[0]]}))
            .await
            .expect("publish");
        assert!(!is_error(&p), "{p:?}");
        s.shutdown().await.ok();
    });
}

/// A scripted VLM on loopback: answers every request with `reply` (status, body), after `delay`.
fn fake_vlm(status: u16, body: &'static str, delay_ms: u64) -> (String, Arc<AtomicBool>) {
    let server = tiny_http::Server::http("127.0.0.1:0").expect("bind loopback");
    let url = format!(
        "http://{}/v1",
        server.server_addr().to_ip().expect("ip address")
    );
    let stop = Arc::new(AtomicBool::new(false));
    let stop2 = stop.clone();
    std::thread::spawn(move || {
        while !stop2.load(Ordering::Relaxed) {
            let Ok(Some(mut req)) = server.recv_timeout(std::time::Duration::from_millis(100))
            else {
                continue;
            };
            let mut sink = Vec::new();
            req.as_reader().read_to_end(&mut sink).ok();
            std::thread::sleep(std::time::Duration::from_millis(delay_ms));
            let content = serde_json::to_string(body).unwrap_or_default();
            let text = if status == 200 {
                format!(
                    "{{\"choices\":[{{\"index\":0,\"message\":{{\"role\":\"assistant\",\"content\":{content}}},\"finish_reason\":\"stop\"}}]}}"
                )
            } else {
                body.to_string()
            };
            req.respond(tiny_http::Response::from_string(text).with_status_code(status))
                .ok();
        }
    });
    (url, stop)
}

#[test]
fn vlm_failures_are_refusals_and_the_server_keeps_serving() {
    let dir = std::env::temp_dir().join(format!("enm-refusals-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = dir.join("fast.toml");
    std::fs::write(&config, "[vlm]\ntimeout_s = 1.0\nmax_retries = 0\n").expect("config");
    let cases = [
        (500, "{\"error\": \"boom\"}", 0, "vlm_http_error"),
        (200, "I can see a chair in the image.", 0, "vlm_malformed"),
        (
            200,
            "{\"boxes\": [{\"label\": \"chair\", \"bbox_2d\": [10, 10, 900, 50], \"confidence\": 0.9}]}",
            0,
            "vlm_box_out_of_image",
        ),
        (200, "{\"boxes\": []}", 1500, "vlm_timeout"),
    ];
    runtime().block_on(async {
        for (status, body, delay, want) in cases {
            let (url, stop) = fake_vlm(status, body, delay);
            let cfg = config.display().to_string();
            let s = serve_sim("flat.json", &["--vlm-base-url", &url, "--config", &cfg]).await;
            let r = s
                .call("ground", json!({"phrase": "chair"}))
                .await
                .expect("a result, not a JSON-RPC error");
            assert!(is_error(&r), "{want}: {r:?}");
            assert_eq!(code(&r), want, "{r:?}");
            // Still serving (obj_999: the background detector may have minted obj_1 by now).
            let r = s
                .call("drive_to", json!({"handle": "obj_999"}))
                .await
                .expect("still serving");
            assert_eq!(code(&r), "unknown_handle");
            s.shutdown().await.ok();
            stop.store(true, Ordering::Relaxed);
        }
    });
}
