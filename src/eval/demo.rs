//! `embodied-nav-mcp demo`: the README's main job. One corpus question, run by the scripted agent
//! (`eval/agent/scripted.rs`) as a real MCP client of `serve --sim` launched as a subprocess: every
//! call and result is printed as the model sees them, the episode is scored as `eval` scores it, and
//! what happened is drawn top-down (the scene, the driven path, the waypoints, the published box in
//! blue, the truth in green).
//!
//! It runs from any folder: its default question is the smoke corpus's object-reference question
//! (`fixtures/corpus-smoke/flat.json`, compiled in, on the built-in flat), and it writes its picture
//! where `--out` says (default `demo.png` in the current folder), with the server's trace and the
//! scene beside it.

use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::config::GeometrySection;
use crate::eval::agent::session::{AgentOptions, AgentSession};
use crate::eval::corpus::{CorpusScene, LoadedScene, QuestionKind, load_corpus};
use crate::eval::episode::Episode;
use crate::eval::runner::{episode_overlay, parse_trace};
use crate::eval::score::{Score, ScoreParams, score_question};
use crate::geometry::Vec2;
use crate::sim::builtin::BuiltinScene;
use crate::sim::topdown::{TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M, draw};

use super::client::SpawnedServer;

/// The smoke corpus, compiled in: the demo's default question comes from it.
const SMOKE_CORPUS: &str = include_str!("../../fixtures/corpus-smoke/flat.json");

/// Arguments of `demo`.
#[derive(clap::Args, Debug)]
pub struct DemoArgs {
    /// A corpus folder to take the question from; unset: the built-in smoke corpus.
    #[arg(long, value_name = "DIR")]
    pub corpus: Option<PathBuf>,
    /// The question's id (e.g. `flat-2`); unset: the corpus's first object-reference question.
    #[arg(long, value_name = "ID")]
    pub question: Option<String>,
    /// Where to write the top-down picture of the run (PNG).
    #[arg(long, default_value = "demo.png")]
    pub out: PathBuf,
    /// Where to keep the server's trace (JSON lines); unset: beside `--out`, as `STEM-trace.jsonl`.
    #[arg(long)]
    pub trace: Option<PathBuf>,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

fn beside(out: &Path, suffix: &str) -> PathBuf {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "demo".into());
    out.with_file_name(format!("{stem}-{suffix}"))
}

/// The corpus the demo reads.
fn corpus(args: &DemoArgs) -> anyhow::Result<Vec<LoadedScene>> {
    match &args.corpus {
        Some(dir) => Ok(load_corpus(dir)?),
        None => {
            let corpus: CorpusScene = serde_json::from_str(SMOKE_CORPUS)
                .context("the built-in smoke corpus does not parse")?;
            Ok(vec![LoadedScene {
                file: PathBuf::from("fixtures/corpus-smoke/flat.json"),
                corpus,
            }])
        }
    }
}

pub fn run(args: &DemoArgs) -> anyhow::Result<()> {
    let binary = std::env::current_exe().context("locating this binary")?;
    let trace_path = args
        .trace
        .clone()
        .unwrap_or_else(|| beside(&args.out, "trace.jsonl"));
    let corpus = corpus(args)?;
    let (loaded, question) = corpus
        .iter()
        .flat_map(|s| s.corpus.questions.iter().map(move |q| (s, q)))
        .find(|(_, q)| match &args.question {
            Some(id) => q.id == *id,
            None => q.truth.kind() == QuestionKind::ObjectReference,
        })
        .with_context(|| match &args.question {
            Some(id) => format!("no question {id:?} in the corpus"),
            None => "the corpus has no object-reference question".into(),
        })?;
    let scene = loaded.load_scene()?;
    // `serve --sim` takes a file: a built-in scene is written beside the picture, where it also
    // documents what the trace is a run of.
    let scene_path = match (loaded.builtin_name(), loaded.scene_path()) {
        (Some(name), _) => {
            let b =
                BuiltinScene::named(name).with_context(|| format!("no built-in scene {name:?}"))?;
            let path = beside(&args.out, "scene.json");
            std::fs::write(&path, b.json).with_context(|| format!("writing {}", path.display()))?;
            path
        }
        (None, Some(path)) => path,
        (None, None) => anyhow::bail!("the question's scene is neither built in nor a file"),
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let (calls, outcome) = runtime.block_on(async {
        let server_args: Vec<String> = vec![
            "serve".into(),
            "--sim".into(),
            scene_path.display().to_string(),
            "--trace".into(),
            trace_path.display().to_string(),
            "--question".into(),
            question.text.clone(),
            "--seed".into(),
            args.seed.to_string(),
        ];
        let server = SpawnedServer::launch(&binary, &server_args).await?;
        println!("question ({}): {}", question.id, question.text);
        let tools = server.client.list_all_tools().await?;
        println!(
            "tools: {}",
            tools
                .iter()
                .map(|t| t.name.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
        let mut session = AgentSession::new(server, AgentOptions::default());
        session.echo = true;
        let outcome = crate::eval::agent::scripted::run(&mut session, &question.text).await;
        let AgentSession { server, calls, .. } = session;
        server.shutdown().await?;
        Ok::<_, anyhow::Error>((calls, outcome))
    })?;

    // Scored and drawn as `eval` does it.
    let text = std::fs::read_to_string(&trace_path)
        .with_context(|| format!("reading {}", trace_path.display()))?;
    let digest = parse_trace(&text)?;
    let mut answer = outcome.answer;
    if answer.marker.is_none() {
        answer.marker = digest.marker;
    }
    let (params, geometry) = (ScoreParams::default(), GeometrySection::default());
    let score = score_question(
        question,
        &scene,
        &answer,
        &digest.trajectory,
        &params,
        &geometry,
    );
    let episode = Episode {
        question: question.id.clone(),
        scene: loaded.corpus.scene.clone(),
        arm: "full".into(),
        repeat: 0,
        seed: args.seed,
        calls,
        answer,
        trajectory: digest.trajectory,
        waypoints: digest.waypoints,
        settles: digest.settles,
        platform_s: digest.platform_s,
        matcher: digest.matcher,
        ending: outcome.ending,
        score,
    };
    println!("\nended: {:?}", episode.ending);
    println!("score: {}", describe(&episode.score));
    let traversable =
        crate::sim::traversable::compute(&scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M)
            .points
            .iter()
            .map(|p| Vec2::new(f64::from(p.x), f64::from(p.y)))
            .collect();
    let overlay = episode_overlay(question, &scene, &episode, &geometry, Some(traversable));
    draw(&scene, &overlay)
        .save_with_format(&args.out, image::ImageFormat::Png)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "\npicture: {} (the path driven, the waypoints, the published box in blue, the truth in green)",
        args.out.display()
    );
    println!("trace: {}", trace_path.display());
    if loaded.builtin_name().is_some() {
        println!("scene: {}", scene_path.display());
    }
    Ok(())
}

/// One line of what the score says.
fn describe(s: &Score) -> String {
    match s {
        Score::InstructionFollowing(i) => format!(
            "{:.2} of {} points, nDTW {:.3}, length ratio {:.2}",
            i.points, i.max_points, i.ndtw, i.length_ratio
        ),
        Score::ObjectReference(r) => format!(
            "3D IoU {:.3} with the target ({}), centre {}",
            r.iou,
            if r.hit { "a hit" } else { "a miss" },
            r.centre_distance_m
                .map_or("-".into(), |d| format!("{d:.2} m away"))
        ),
        Score::Numerical(n) => format!(
            "answered {:?}, truth {}: {}",
            n.answer,
            n.truth,
            if n.exact { "exact" } else { "wrong" }
        ),
    }
}
