//! `embodied-nav-mcp demo`: the README's main job. Launches `serve --sim` on a fixture scene as a
//! subprocess, speaks MCP to it like an agent answering "find the chair closest to the table"
//! (ground -> ground -> nearest -> drive_to -> publish), prints every call and result as the model
//! sees them, and draws what happened top-down.
//!
//! It runs from any folder: its default scene (`fixtures/scenes/flat.json`) is compiled in, and it
//! writes its picture where `--out` says (default `demo.png` in the current folder), with the
//! server's trace beside it (and the built-in scene, which that trace is a run of).

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde_json::{Value, json};

use crate::geometry::{OrientedBox, Vec2, Vec3};
use crate::sim::builtin::BuiltinScene;
use crate::sim::scene_io::load_scene;
use crate::sim::topdown::{TopdownOverlay, draw};

use super::client::{SpawnedServer, image_count, result_text};

/// Arguments of `demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// Scene to run on; unset: the built-in flat (`fixtures/scenes/flat.json`, compiled in).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// What to find.
    #[arg(long, default_value = "chair")]
    pub target: String,
    /// What it is closest to.
    #[arg(long, default_value = "table")]
    pub anchor: String,
    /// Where to write the top-down picture of the run (PNG).
    #[arg(long, default_value = "demo.png")]
    pub out: PathBuf,
    /// Where to keep the server's trace (JSON lines); unset: beside `--out`, as `STEM-trace.jsonl`.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn show(step: &str, args: &Value, r: &rmcp::model::CallToolResult) {
    let status = if r.is_error == Some(true) {
        "isError"
    } else {
        "ok"
    };
    println!("\n>>> {step} {args}");
    println!("<<< {status}: {}", result_text(r));
    let images = image_count(r);
    if images > 0 {
        println!("    (+ {images} image of the camera face)");
    }
}

/// Handles listed under `field`, the measured ones first (a comparative needs measured boxes).
fn handles_of(r: &rmcp::model::CallToolResult, field: &str) -> Vec<String> {
    let mut rows: Vec<(bool, String)> = r
        .structured_content
        .as_ref()
        .and_then(|v| v.get(field))
        .and_then(Value::as_array)
        .map(|a| {
            a.iter()
                .filter_map(|c| {
                    let h = c.get("handle").and_then(Value::as_str)?;
                    Some((
                        c.get("measured").and_then(Value::as_bool).unwrap_or(false),
                        h.to_string(),
                    ))
                })
                .collect()
        })
        .unwrap_or_default();
    rows.sort_by_key(|(measured, _)| !*measured);
    rows.into_iter().map(|(_, h)| h).collect()
}

/// `out`'s sibling `STEM-suffix` (`demo.png` -> `demo-trace.jsonl`).
fn beside(out: &Path, suffix: &str) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "demo".into());
    out.with_file_name(format!("{stem}-{suffix}"))
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let binary = std::env::current_exe().context("locating this binary")?;
    let trace_path = args
        .trace
        .clone()
        .unwrap_or_else(|| beside(&args.out, "trace.jsonl"));
    // `serve --sim` takes a file: the built-in scene is written beside the picture, where it also
    // documents what the trace is a run of.
    let (scene, scene_path) = match &args.scene {
        Some(path) => (load_scene(path)?, path.clone()),
        None => {
            // The demo's default scene is compiled in, so an installed binary needs no source tree.
            let flat = BuiltinScene::named("flat").context("the built-in flat scene is missing")?;
            let scene = flat.scene()?;
            let path = beside(&args.out, "scene.json");
            std::fs::write(&path, flat.json)
                .with_context(|| format!("writing {}", path.display()))?;
            (scene, path)
        }
    };
    let question = format!("Find the {} closest to the {}.", args.target, args.anchor);
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let published = runtime.block_on(async {
        let server_args: Vec<String> = vec![
            "serve".into(),
            "--sim".into(),
            scene_path.display().to_string(),
            "--trace".into(),
            trace_path.display().to_string(),
            "--question".into(),
            question.clone(),
            "--seed".into(),
            args.seed.to_string(),
        ];
        let server = SpawnedServer::launch(&binary, &server_args).await?;
        println!("question: {question}");
        let tools = server.client.list_all_tools().await?;
        println!(
            "tools: {}",
            tools
                .iter()
                .map(|t| t.name.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );

        let a = json!({ "phrase": args.target });
        let targets = server.call("ground", a.clone()).await?;
        show("ground", &a, &targets);
        let a = json!({ "phrase": args.anchor });
        let anchors = server.call("ground", a.clone()).await?;
        show("ground", &a, &anchors);
        let mut candidates = handles_of(&targets, "candidates");
        candidates.extend(handles_of(&targets, "earlier_seen"));
        let anchor = handles_of(&anchors, "candidates")
            .into_iter()
            .chain(handles_of(&anchors, "earlier_seen"))
            .next();
        let Some(anchor) = anchor else {
            anyhow::bail!(
                "no {} was found from the spawn; try another scene or --anchor",
                args.anchor
            );
        };
        let a = json!({ "candidates": candidates, "anchor": anchor });
        let nearest = server.call("nearest", a.clone()).await?;
        show("nearest", &a, &nearest);
        let Some(answer) = nearest
            .structured_content
            .as_ref()
            .and_then(|v| v.get("handle"))
            .and_then(Value::as_str)
            .map(str::to_string)
        else {
            anyhow::bail!("nearest gave no answer");
        };
        let a = json!({ "handle": answer });
        let drive = server.call("drive_to", a.clone()).await?;
        show("drive_to", &a, &drive);
        let a = json!({ "handles": [answer] });
        let publish = server.call("publish", a.clone()).await?;
        show("publish", &a, &publish);
        server.shutdown().await?;
        Ok::<_, anyhow::Error>(publish.structured_content)
    })?;

    // The picture: the scene, the path driven (from the trace), the waypoints, the published box.
    let text = std::fs::read_to_string(&trace_path)
        .with_context(|| format!("reading {}", trace_path.display()))?;
    let mut overlay = TopdownOverlay::default();
    for line in text.lines() {
        let Ok(ev) = serde_json::from_str::<Value>(line) else {
            continue;
        };
        let body = &ev["body"];
        match ev["kind"].as_str() {
            Some("frame") if body["type"] == "odometry" => {
                if let (Some(x), Some(y)) = (body["pose"][0].as_f64(), body["pose"][1].as_f64()) {
                    overlay.trajectory.push(Vec2::new(x, y));
                }
            }
            Some("pose2d") => {
                if let (Some(x), Some(y)) = (body["x"].as_f64(), body["y"].as_f64()) {
                    overlay.waypoints.push(Vec2::new(x, y));
                }
            }
            _ => {}
        }
    }
    if let Some(b) = published.as_ref().and_then(|p| p.get("box")) {
        let v = |k: &str, i: usize| b[k][i].as_f64().unwrap_or(0.0);
        let yaw = b["yaw_deg"].as_f64().unwrap_or(0.0).to_radians();
        let published_box = OrientedBox::new(
            Vec3::new(v("centre", 0), v("centre", 1), v("centre", 2)),
            Vec3::new(v("size", 0), v("size", 1), v("size", 2)),
            yaw,
        );
        overlay.highlights.push((published_box, [0, 160, 255]));
    }
    if let Some(last) = overlay.trajectory.last() {
        overlay.rest_poses.push(*last);
    }
    draw(&scene, &overlay)
        .save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "\npicture: {} (the path driven, the waypoint sent, the published box in blue)",
        args.out.display()
    );
    println!("trace: {}", trace_path.display());
    if args.scene.is_none() {
        println!("scene: {}", scene_path.display());
    }
    Ok(())
}
