//! The runner: every (question, arm, repeat) of a corpus as an episode of `serve --sim` driven by an
//! agent over MCP, in parallel, resumable, sliceable across machines.
//!
//! The episode list is scene file order, question order, arm order, repeat. Each episode's seed
//! comes from `--seed`, the question id and the repeat, not the arm: arms are paired on the same
//! seed. `--shard K/N` keeps the episodes whose index is `K-1` modulo `N`. An episode whose
//! `OUT/episodes/<key>.json` exists is skipped (files are written whole, then renamed into place).
//!
//! Output folder (`--out`):
//! - `arms/<arm>.toml`: each arm's server configuration (the `--config` file with the arm's
//!   overrides); `arms/<arm>.budget<S>.toml` for questions with their own budget.
//! - `scenes/<name>.json`: built-in scenes written out for `serve --sim`.
//! - `episodes/<key>.json`: one [`Episode`] each (`<key>` = `<question>__<arm>__r<repeat>`).
//! - `traces/<key>.jsonl`: the server's trace of that episode.
//! - `png/<key>.png`: its top-down map.
//! - `report.md`, `episodes.csv`, `summary.png`: the report (deterministic, [`super::report`]).
//! - `timing.json`: wall time of the last run (kept out of the report).

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use futures::StreamExt;
use serde_json::Value;

use crate::config::{Config, GeometrySection};
use crate::eval::agent::session::{AgentOptions, AgentSession};
use crate::eval::agent::{AgentKind, run_agent};
use crate::eval::arms::{self, Arm};
use crate::eval::client::SpawnedServer;
use crate::eval::corpus::{Constraint, LoadedScene, Question, Truth, load_corpus};
use crate::eval::episode::write_atomic;
use crate::eval::episode::{Answer, AnswerBox, Ending, Episode, MatcherRecord, Settle};
use crate::eval::score::{
    InstructionScore, NumericalScore, ReferenceScore, Sample, Score, ScoreParams,
};
use crate::geometry::{KeepOut, OrientedBox, Vec2, Vec3, passage_segment};
use crate::sim::scene::Scene;
use crate::sim::topdown::{self, TopdownOverlay};

/// One slice of the episode list: `K/N` keeps the episodes with index `% N == K - 1`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// 1-based.
    pub k: usize,
    pub n: usize,
}

impl std::str::FromStr for Shard {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("--shard wants K/N with 1 <= K <= N (e.g. 2/8), not {s:?}");
        let (k, n) = s.split_once('/').ok_or_else(bad)?;
        let k: usize = k.trim().parse().map_err(|_| bad())?;
        let n: usize = n.trim().parse().map_err(|_| bad())?;
        if n == 0 || k == 0 || k > n {
            return Err(bad());
        }
        Ok(Shard { k, n })
    }
}

impl Shard {
    pub fn keeps(&self, index: usize) -> bool {
        index % self.n == self.k - 1
    }
}

/// One episode to run.
#[derive(Debug, Clone, PartialEq)]
pub struct EpisodeSpec {
    /// Position in the full episode list (before sharding).
    pub index: usize,
    /// Indices into the corpus: scene file, question in it, arm in the arm list.
    pub scene: usize,
    pub question: usize,
    pub arm: usize,
    pub repeat: u32,
    pub seed: u64,
    /// `<question>__<arm>__r<repeat>`: the file names of the episode's outputs.
    pub key: String,
}

/// FNV-1a, 64 bit: a hash that is the same on every platform and release (std's is not).
fn fnv1a(bytes: &[u8], mut h: u64) -> u64 {
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The seed of an episode: from the run's seed, the question id and the repeat (never the arm, so
/// arms are paired on the same simulator noise and simulated VLM).
pub fn episode_seed(seed: u64, question_id: &str, repeat: u32) -> u64 {
    let mut h = fnv1a(&seed.to_le_bytes(), 0xcbf2_9ce4_8422_2325);
    h = fnv1a(question_id.as_bytes(), h);
    h = fnv1a(&repeat.to_le_bytes(), h);
    // splitmix64's finaliser: nearby inputs give unrelated seeds.
    h = (h ^ (h >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    h = (h ^ (h >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    h ^ (h >> 31)
}

/// A file-name-safe form of a question id or arm name.
fn safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' || c == '.' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// The key of an episode's files.
pub fn episode_key(question_id: &str, arm: &str, repeat: u32) -> String {
    format!("{}__{}__r{repeat}", safe(question_id), safe(arm))
}

/// The full episode list: scene file order, question order, arm order, repeat.
pub fn plan_episodes(
    scenes: &[LoadedScene],
    arms: &[Arm],
    repeats: u32,
    seed: u64,
) -> Vec<EpisodeSpec> {
    let mut out = Vec::new();
    for (si, s) in scenes.iter().enumerate() {
        for (qi, q) in s.corpus.questions.iter().enumerate() {
            for (ai, a) in arms.iter().enumerate() {
                for r in 0..repeats {
                    out.push(EpisodeSpec {
                        index: out.len(),
                        scene: si,
                        question: qi,
                        arm: ai,
                        repeat: r,
                        seed: episode_seed(seed, &q.id, r),
                        key: episode_key(&q.id, &a.name, r),
                    });
                }
            }
        }
    }
    out
}

/// The episodes of one shard (all of them without one).
pub fn select_shard(specs: Vec<EpisodeSpec>, shard: Option<Shard>) -> Vec<EpisodeSpec> {
    match shard {
        Some(s) => specs.into_iter().filter(|e| s.keeps(e.index)).collect(),
        None => specs,
    }
}

pub fn episode_path(out: &Path, key: &str) -> PathBuf {
    out.join("episodes").join(format!("{key}.json"))
}

pub fn trace_path(out: &Path, key: &str) -> PathBuf {
    out.join("traces").join(format!("{key}.jsonl"))
}

pub fn png_path(out: &Path, key: &str) -> PathBuf {
    out.join("png").join(format!("{key}.png"))
}

/// Split off the episodes already finished under `out` (resumption): `(to run, skipped)`.
pub fn pending(specs: Vec<EpisodeSpec>, out: &Path) -> (Vec<EpisodeSpec>, usize) {
    let before = specs.len();
    let left: Vec<EpisodeSpec> = specs
        .into_iter()
        .filter(|e| !episode_path(out, &e.key).is_file())
        .collect();
    let skipped = before - left.len();
    (left, skipped)
}

// ---- the trace ---------------------------------------------------------------------------------

/// What the runner reads from a server's trace.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct TraceDigest {
    /// Odometry poses, time since the question began.
    pub trajectory: Vec<Sample>,
    /// Every Pose2D sent.
    pub waypoints: Vec<[f64; 2]>,
    /// Each finished drive_to (status other than `moved`): where it aimed and where it ended.
    pub settles: Vec<Settle>,
    /// Platform time from the question's start to the last event (s).
    pub platform_s: f64,
    /// The last Marker sent.
    pub marker: Option<AnswerBox>,
    /// The last count sent.
    pub count: Option<i64>,
    /// The label matcher the server named (its `matcher` event).
    pub matcher: Option<MatcherRecord>,
}

/// Why a trace could not be read.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("trace line {line}: {message}")]
pub struct TraceError {
    pub line: usize,
    pub message: String,
}

fn xy(v: &Value) -> Option<[f64; 2]> {
    match v {
        Value::Array(a) if a.len() >= 2 => Some([a[0].as_f64()?, a[1].as_f64()?]),
        Value::Object(m) => Some([m.get("x")?.as_f64()?, m.get("y")?.as_f64()?]),
        _ => None,
    }
}

fn xyz(v: &Value) -> Option<[f64; 3]> {
    let a = v.as_array()?;
    Some([
        a.first()?.as_f64()?,
        a.get(1)?.as_f64()?,
        a.get(2)?.as_f64()?,
    ])
}

/// Read a `serve --trace` file (JSON lines `{kind, stamp_ns, body}`). Time 0 is the question's
/// start: the stamp of the first `question` event, else the platform's 0 (a `--question` session
/// begins when the server starts). A last line cut short (the server killed mid-write) is ignored;
/// a bad line before it is an error.
pub fn parse_trace(text: &str) -> Result<TraceDigest, TraceError> {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    let mut events: Vec<(String, u64, Value)> = Vec::with_capacity(lines.len());
    for (i, l) in lines.iter().enumerate() {
        let v: Value = match serde_json::from_str(l) {
            Ok(v) => v,
            Err(_) if i + 1 == lines.len() => break,
            Err(e) => {
                return Err(TraceError {
                    line: i + 1,
                    message: e.to_string(),
                });
            }
        };
        let kind = v.get("kind").and_then(Value::as_str);
        let stamp = v.get("stamp_ns").and_then(Value::as_u64);
        let (Some(kind), Some(stamp)) = (kind, stamp) else {
            return Err(TraceError {
                line: i + 1,
                message: "not a trace event (kind, stamp_ns, body)".into(),
            });
        };
        let body = v.get("body").cloned().unwrap_or(Value::Null);
        events.push((kind.to_string(), stamp, body));
    }
    let start_ns = events
        .iter()
        .find(|(k, _, _)| k == "question")
        .map_or(0, |(_, s, _)| *s);
    let t = |stamp: u64| stamp.saturating_sub(start_ns) as f64 / 1e9;
    let mut d = TraceDigest::default();
    for (kind, stamp, body) in &events {
        if kind == "matcher" {
            // Named when the server starts, before any question.
            d.matcher = serde_json::from_value(body.clone()).ok();
            continue;
        }
        if *stamp < start_ns {
            continue;
        }
        d.platform_s = d.platform_s.max(t(*stamp));
        match kind.as_str() {
            "frame" if body.get("type").and_then(Value::as_str) == Some("odometry") => {
                if let Some([x, y]) = body.get("pose").and_then(xy) {
                    d.trajectory.push(Sample {
                        t_s: t(*stamp),
                        x,
                        y,
                    });
                }
            }
            "pose2d" => {
                if let Some(p) = xy(body) {
                    d.waypoints.push(p);
                }
            }
            "result" if body.get("tool").and_then(Value::as_str) == Some("drive_to") => {
                let r = body.get("result").unwrap_or(&Value::Null);
                let moving = r.get("status").and_then(Value::as_str) == Some("moved");
                let predicted = r.get("predicted_rest").and_then(xy);
                let settled = r.get("pose").and_then(xy);
                if let (false, Some(p), Some(s)) = (moving, predicted, settled) {
                    d.settles.push(Settle {
                        predicted: p,
                        settled: s,
                        gap_m: (p[0] - s[0]).hypot(p[1] - s[1]),
                    });
                }
            }
            "marker" => {
                let centre = body.get("centre").and_then(xyz);
                let size = body.get("size").and_then(xyz);
                let yaw = body.get("yaw").and_then(Value::as_f64).unwrap_or(0.0);
                if let (Some(centre), Some(size)) = (centre, size) {
                    d.marker = Some(AnswerBox {
                        centre,
                        size,
                        yaw_deg: yaw.to_degrees(),
                    });
                }
            }
            "count" => {
                if let Some(c) = body.get("count").and_then(Value::as_i64) {
                    d.count = Some(c);
                }
            }
            _ => {}
        }
    }
    Ok(d)
}

// ---- scoring and drawing -----------------------------------------------------------------------

/// A zero score of the question's kind, for an episode the scorer could not score.
pub fn zero_score(truth: &Truth, params: &ScoreParams) -> Score {
    match truth {
        Truth::InstructionFollowing { .. } => Score::InstructionFollowing(InstructionScore {
            points: 0.0,
            max_points: params.instruction_points,
            constraints: Vec::new(),
            ndtw: 0.0,
            length_ratio: 0.0,
            driven_m: 0.0,
            reference_m: 0.0,
        }),
        Truth::ObjectReference { .. } => Score::ObjectReference(ReferenceScore {
            answered: false,
            iou: 0.0,
            hit: false,
            centre_distance_m: None,
            overlaps_object: None,
        }),
        Truth::Numerical { count, .. } => Score::Numerical(NumericalScore {
            answer: None,
            truth: *count,
            exact: false,
        }),
    }
}

fn object_box(scene: &Scene, id: u32) -> Option<OrientedBox> {
    scene.objects.iter().find(|o| o.id == id).map(|o| o.bbox())
}

/// A keep-out as a polygon to draw: a zone's corners, a corridor's rectangle (its segment widened
/// each side and lengthened by the half width at both ends).
pub fn keep_out_polygon(k: &KeepOut) -> Vec<Vec2> {
    match k {
        KeepOut::Zone { footprint } => footprint.corners_xy().to_vec(),
        KeepOut::Corridor {
            segment,
            half_width_m,
        } => {
            let (a, b) = (segment.a, segment.b);
            let d = b - a;
            let len = d.norm();
            let u = if len > 1e-9 {
                d * (1.0 / len)
            } else {
                Vec2::new(1.0, 0.0)
            };
            let n = u.perp() * *half_width_m;
            let (a, b) = (a - u * *half_width_m, b + u * *half_width_m);
            vec![a + n, b + n, b - n, a - n]
        }
    }
}

/// The overlay of an episode's top-down map: the reference path, the driven path, the waypoints
/// and where each drive settled, the destinations, the keep-outs, the published box (blue) and the
/// truth's boxes (green: the target, or the objects counted).
pub fn episode_overlay(
    question: &Question,
    scene: &Scene,
    episode: &Episode,
    geometry: &GeometrySection,
    traversable: Option<Vec<Vec2>>,
) -> TopdownOverlay {
    let mut o = TopdownOverlay {
        traversable,
        trajectory: episode
            .trajectory
            .iter()
            .map(|s| Vec2::new(s.x, s.y))
            .collect(),
        waypoints: episode
            .waypoints
            .iter()
            .map(|p| Vec2::new(p[0], p[1]))
            .collect(),
        rest_poses: episode
            .settles
            .iter()
            .map(|s| Vec2::new(s.settled[0], s.settled[1]))
            .collect(),
        ..Default::default()
    };
    const TRUTH: [u8; 3] = [0, 170, 60];
    const ANSWER: [u8; 3] = [0, 60, 255];
    match &question.truth {
        Truth::InstructionFollowing {
            constraints,
            reference_path,
        } => {
            o.reference_path = reference_path
                .iter()
                .map(|p| Vec2::new(p[0], p[1]))
                .collect();
            for c in constraints {
                match *c {
                    Constraint::GoTo { object }
                    | Constraint::GoNear { object }
                    | Constraint::StopAt { object } => {
                        if let Some(b) = object_box(scene, object) {
                            o.destinations.push(b.centre.xy());
                        }
                    }
                    Constraint::AvoidNear { object } => {
                        if let Some(b) = object_box(scene, object) {
                            o.keep_outs
                                .push(keep_out_polygon(&KeepOut::near(&b, geometry.near_margin_m)));
                        }
                    }
                    Constraint::AvoidBetween { a, b } => {
                        if let (Some(a), Some(b)) = (object_box(scene, a), object_box(scene, b)) {
                            let p = passage_segment(&a, &b);
                            o.keep_outs.push(keep_out_polygon(&KeepOut::corridor(
                                &p,
                                geometry.corridor_half_width_m,
                            )));
                        }
                    }
                    Constraint::PassBetween { .. } | Constraint::PassNear { .. } => {}
                }
            }
        }
        Truth::ObjectReference { target } => {
            if let Some(b) = object_box(scene, *target) {
                o.highlights.push((b, TRUTH));
            }
        }
        Truth::Numerical { counted, .. } => {
            for id in counted {
                if let Some(b) = object_box(scene, *id) {
                    o.highlights.push((b, TRUTH));
                }
            }
        }
    }
    if let Some(m) = episode.answer.marker {
        let b = OrientedBox::new(
            Vec3::new(m.centre[0], m.centre[1], m.centre[2]),
            Vec3::new(m.size[0], m.size[1], m.size[2]),
            m.yaw_deg.to_radians(),
        );
        o.highlights.push((b, ANSWER));
    }
    o
}

// ---- running -----------------------------------------------------------------------------------

/// What a run is asked to do.
#[derive(Debug, Clone)]
pub struct RunParams {
    /// The `embodied-nav-mcp` binary to launch (`std::env::current_exe()` from the command line).
    pub binary: PathBuf,
    pub corpus: PathBuf,
    pub agent: AgentKind,
    pub arms: Vec<Arm>,
    pub repeats: u32,
    pub seed: u64,
    pub out: PathBuf,
    /// Episodes at once.
    pub jobs: usize,
    pub shard: Option<Shard>,
    /// The user's `--config` (the servers' base configuration and the `[score]` section).
    pub config: Option<PathBuf>,
    /// Draw the progress bar (it is hidden anyway when stderr is not a terminal).
    pub progress: bool,
    /// Draw each episode's top-down PNG.
    pub pngs: bool,
    /// Record each episode's server to `OUT/mcap/<key>.mcap` (`serve --record`: the sensors
    /// decimated as `[record]` says, every waypoint, marker and count, and the tool calls).
    pub record: bool,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct RunSummary {
    /// Episodes in the whole list, in this shard, already finished, run now, failed of those.
    pub planned: usize,
    pub in_shard: usize,
    pub skipped: usize,
    pub ran: usize,
    pub failed: usize,
    pub wall_s: f64,
    pub jobs: usize,
}

struct SceneCtx {
    /// The file `serve --sim` loads.
    path: PathBuf,
    scene: Arc<Scene>,
    /// Its traversable points for the PNGs, computed once.
    traversable: Option<Vec<Vec2>>,
}

struct Ctx {
    binary: PathBuf,
    out: PathBuf,
    agent: AgentKind,
    arms: Vec<Arm>,
    /// The user's configuration table (merged under each arm's overrides).
    user_table: Option<toml::Table>,
    scenes: Vec<SceneCtx>,
    corpus: Vec<LoadedScene>,
    score: ScoreParams,
    geometry: GeometrySection,
    pngs: bool,
    record: bool,
}

/// The scene file `serve --sim` loads: the corpus's own, or a built-in written out once.
fn scene_file(out: &Path, s: &LoadedScene) -> anyhow::Result<PathBuf> {
    if let Some(name) = s.builtin_name() {
        let b = crate::sim::builtin::BuiltinScene::named(name)
            .with_context(|| format!("no built-in scene is called {name:?}"))?;
        let path = out.join("scenes").join(format!("{}.json", safe(name)));
        if !path.is_file() {
            write_atomic(&path, b.json.as_bytes())
                .with_context(|| format!("writing {}", path.display()))?;
        }
        return Ok(path);
    }
    s.scene_path().context("the corpus names no scene file")
}

/// The configuration file of an episode: the arm's, or for a question with its own budget the
/// arm's with `[budget] question_s` set.
fn episode_config(ctx: &Ctx, arm: &Arm, question: &Question) -> anyhow::Result<PathBuf> {
    let Some(b) = question.budget_s else {
        return Ok(arms::config_path(&ctx.out, &arm.name));
    };
    let path = ctx
        .out
        .join("arms")
        .join(format!("{}.budget{b}.toml", arm.name));
    if !path.is_file() {
        let mut t = arms::server_config(ctx.user_table.as_ref(), arm);
        let mut budget = toml::Table::new();
        budget.insert("question_s".into(), toml::Value::Float(b));
        let mut over = toml::Table::new();
        over.insert("budget".into(), toml::Value::Table(budget));
        arms::merge(&mut t, &over);
        write_atomic(&path, toml::to_string(&t)?.as_bytes())?;
    }
    Ok(path)
}

/// The agent's part of an episode: launch, answer, shut down. Errors are the runner's (the server
/// would not start); the agent's own failures are in its outcome.
async fn drive_episode(
    ctx: &Ctx,
    spec: &EpisodeSpec,
    scene_path: &Path,
    question: &Question,
    options: AgentOptions,
    config: &Path,
    trace: &Path,
) -> anyhow::Result<(Vec<crate::eval::episode::CallRecord>, Answer, Ending)> {
    let args: Vec<String> = vec![
        "serve".into(),
        "--sim".into(),
        scene_path.display().to_string(),
        "--seed".into(),
        spec.seed.to_string(),
        "--question".into(),
        question.text.clone(),
        "--trace".into(),
        trace.display().to_string(),
        "--config".into(),
        config.display().to_string(),
    ];
    let mut command = tokio::process::Command::new(&ctx.binary);
    command.args(&args);
    if ctx.record {
        let mcap = ctx.out.join("mcap").join(format!("{}.mcap", spec.key));
        if let Some(dir) = mcap.parent() {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        command.arg("--record").arg(&mcap);
    }
    // Many servers share stderr with the progress bar: warnings only, unless the user chose.
    if crate::config::log_filter_from_env().is_none() {
        command.env(
            crate::config::LOG_FILTER_ENV,
            "warn,rustdds=off,ros2_client=off",
        );
    }
    let server = SpawnedServer::launch_command(command)
        .await
        .with_context(|| format!("launching {}", ctx.binary.display()))?;
    let mut session = AgentSession::new(server, options);
    // An agent that panics is one episode's failure, not the run's.
    let outcome = futures::FutureExt::catch_unwind(std::panic::AssertUnwindSafe(run_agent(
        &ctx.agent,
        &mut session,
        &question.text,
    )))
    .await
    .unwrap_or_else(|_| crate::eval::agent::AgentOutcome {
        answer: Answer::default(),
        ending: Ending::GaveUp {
            reason: "runner: the agent panicked".into(),
        },
        plan: None,
    });
    let AgentSession { server, calls, .. } = session;
    let status = server.shutdown().await;
    let ending = match (&outcome.ending, status) {
        (_, Ok(s)) if s.success() => outcome.ending.clone(),
        // The server failed under the agent: say so unless the agent already did.
        (Ending::Agent | Ending::Budget, Ok(s)) => Ending::GaveUp {
            reason: format!("runner: the server exited with {s}"),
        },
        (Ending::Agent | Ending::Budget, Err(e)) => Ending::GaveUp {
            reason: format!("runner: waiting for the server: {e}"),
        },
        (other, _) => other.clone(),
    };
    Ok((calls, outcome.answer, ending))
}

/// One episode, start to file. Never fails: a runner error is recorded as the episode's ending.
async fn run_episode(ctx: Arc<Ctx>, spec: EpisodeSpec) -> (String, bool) {
    let loaded = &ctx.corpus[spec.scene];
    let question = loaded.corpus.questions[spec.question].clone();
    let arm = ctx.arms[spec.arm].clone();
    let sc = &ctx.scenes[spec.scene];
    let trace = trace_path(&ctx.out, &spec.key);
    let driven = match episode_config(&ctx, &arm, &question) {
        Ok(config) => {
            drive_episode(&ctx, &spec, &sc.path, &question, arm.agent, &config, &trace).await
        }
        Err(e) => Err(e),
    };
    let (calls, mut answer, mut ending) = match driven {
        Ok(v) => v,
        Err(e) => (
            Vec::new(),
            Answer::default(),
            Ending::GaveUp {
                reason: format!("runner: {e:#}"),
            },
        ),
    };
    let digest = match std::fs::read_to_string(&trace) {
        Ok(text) => parse_trace(&text).unwrap_or_else(|e| {
            if !matches!(ending, Ending::GaveUp { .. }) {
                ending = Ending::GaveUp {
                    reason: format!("runner: {e}"),
                };
            }
            TraceDigest::default()
        }),
        Err(_) => TraceDigest::default(),
    };
    if answer.marker.is_none() {
        answer.marker = digest.marker;
    }
    if answer.count.is_none() {
        answer.count = digest.count;
    }
    let episode = Episode {
        question: question.id.clone(),
        scene: loaded.corpus.scene.clone(),
        arm: arm.name.clone(),
        repeat: spec.repeat,
        seed: spec.seed,
        calls,
        answer,
        trajectory: digest.trajectory,
        waypoints: digest.waypoints,
        settles: digest.settles,
        platform_s: digest.platform_s,
        matcher: digest.matcher,
        ending,
        score: zero_score(&question.truth, &ctx.score),
    };
    // Scoring and drawing are CPU work, and a scorer that panics must not take the run down.
    let work_ctx = ctx.clone();
    let scene = sc.scene.clone();
    let png = png_path(&ctx.out, &spec.key);
    let work = tokio::task::spawn_blocking(move || {
        let mut e = episode;
        let scored = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            crate::eval::score::score_question(
                &question,
                &scene,
                &e.answer,
                &e.trajectory,
                &work_ctx.score,
                &work_ctx.geometry,
            )
        }));
        match scored {
            Ok(s) => e.score = s,
            Err(_) => {
                e.ending = Ending::GaveUp {
                    reason: match &e.ending {
                        Ending::GaveUp { reason } if reason.starts_with("runner:") => {
                            format!("{reason}; the scorer panicked")
                        }
                        _ => "runner: the scorer panicked".into(),
                    },
                };
            }
        }
        if work_ctx.pngs {
            let trav = work_ctx.scenes[spec.scene].traversable.clone();
            let overlay = episode_overlay(&question, &scene, &e, &work_ctx.geometry, trav);
            let img = topdown::draw(&scene, &overlay);
            if let Some(dir) = png.parent() {
                std::fs::create_dir_all(dir).ok();
            }
            if let Err(err) = img.save_with_format(&png, image::ImageFormat::Png) {
                tracing::warn!(path = %png.display(), error = %err, "episode PNG not written");
            }
        }
        e
    });
    let episode = match work.await {
        Ok(e) => e,
        Err(e) => {
            tracing::error!(key = %spec.key, error = %e, "episode lost");
            return (spec.key, false);
        }
    };
    let ok = !matches!(&episode.ending, Ending::GaveUp { reason } if reason.starts_with("runner:"));
    let written = serde_json::to_vec_pretty(&episode)
        .map_err(std::io::Error::other)
        .and_then(|bytes| write_atomic(&episode_path(&ctx.out, &spec.key), &bytes));
    if let Err(e) = written {
        tracing::error!(key = %spec.key, error = %e, "episode file not written");
        return (spec.key, false);
    }
    (spec.key, ok)
}

/// Run the episodes of `params` that are not finished yet, then write the report.
pub fn run(params: &RunParams) -> anyhow::Result<RunSummary> {
    let started = Instant::now();
    anyhow::ensure!(params.repeats >= 1, "--repeats must be at least 1");
    let corpus = load_corpus(&params.corpus)?;
    let config = match &params.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    let user_table = params.config.as_deref().map(arms::read_table).transpose()?;
    std::fs::create_dir_all(&params.out)
        .with_context(|| format!("creating {}", params.out.display()))?;
    for a in &params.arms {
        arms::write_config(&params.out, user_table.as_ref(), a)?;
    }
    let all = plan_episodes(&corpus, &params.arms, params.repeats, params.seed);
    let planned = all.len();
    let shard = select_shard(all, params.shard);
    let in_shard = shard.len();
    let (todo, skipped) = pending(shard, &params.out);
    let mut scenes = Vec::with_capacity(corpus.len());
    for (i, s) in corpus.iter().enumerate() {
        let used = todo.iter().any(|e| e.scene == i);
        let scene = s.load_scene()?;
        let traversable = (used && params.pngs).then(|| match &scene.traversable {
            Some(t) => t.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
            None => crate::sim::traversable::compute(
                &scene,
                topdown::TRAVERSABLE_CLEARANCE_M,
                topdown::TRAVERSABLE_RESOLUTION_M,
            )
            .points
            .iter()
            .map(|p| Vec2::new(p.x as f64, p.y as f64))
            .collect(),
        });
        scenes.push(SceneCtx {
            path: if used {
                scene_file(&params.out, s)?
            } else {
                PathBuf::new()
            },
            scene: Arc::new(scene),
            traversable,
        });
    }
    for dir in ["episodes", "traces", "png"] {
        std::fs::create_dir_all(params.out.join(dir))?;
    }
    let ctx = Arc::new(Ctx {
        binary: params.binary.clone(),
        out: params.out.clone(),
        agent: params.agent.clone(),
        arms: params.arms.clone(),
        user_table,
        scenes,
        corpus,
        score: config.score.clone(),
        geometry: config.geometry.clone(),
        pngs: params.pngs,
        record: params.record,
    });
    let jobs = params.jobs.max(1);
    let bar = if params.progress {
        indicatif::ProgressBar::with_draw_target(
            Some(todo.len() as u64),
            indicatif::ProgressDrawTarget::stderr(),
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    if let Ok(style) = indicatif::ProgressStyle::with_template(
        "{elapsed_precise} [{bar:30}] {pos}/{len} episodes, {msg}",
    ) {
        bar.set_style(style.progress_chars("=> "));
    }
    let ran = todo.len();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    let failed = runtime.block_on(async {
        let mut failed = 0usize;
        let mut stream = futures::stream::iter(todo)
            .map(|spec| run_episode(ctx.clone(), spec))
            .buffer_unordered(jobs);
        while let Some((key, ok)) = stream.next().await {
            if !ok {
                failed += 1;
                bar.println(format!("episode {key} failed (recorded)"));
            }
            bar.set_message(format!("{failed} failed"));
            bar.inc(1);
        }
        failed
    });
    bar.finish_and_clear();
    super::report::write_report(&params.out)?;
    let summary = RunSummary {
        planned,
        in_shard,
        skipped,
        ran,
        failed,
        wall_s: (started.elapsed().as_secs_f64() * 1000.0).round() / 1000.0,
        jobs,
    };
    write_atomic(
        &params.out.join("timing.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    Ok(summary)
}

/// `eval merge`: copy every shard's episodes (and traces, PNGs, arm configurations, scenes) into
/// `out`, then write the report over all of them. Two shards holding the same episode with
/// different contents is an error.
pub fn merge(out: &Path, shards: &[PathBuf]) -> anyhow::Result<usize> {
    let mut episodes = 0;
    for dir in ["episodes", "traces", "png", "arms", "scenes"] {
        std::fs::create_dir_all(out.join(dir))?;
    }
    for shard in shards {
        for dir in ["episodes", "traces", "png", "arms", "scenes"] {
            let from = shard.join(dir);
            let Ok(entries) = std::fs::read_dir(&from) else {
                continue;
            };
            let mut files: Vec<PathBuf> = entries
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| {
                    p.is_file()
                        && !p
                            .file_name()
                            .is_some_and(|n| n.to_string_lossy().starts_with('.'))
                })
                .collect();
            files.sort();
            for f in files {
                let Some(name) = f.file_name() else { continue };
                let to = out.join(dir).join(name);
                let bytes =
                    std::fs::read(&f).with_context(|| format!("reading {}", f.display()))?;
                if to.is_file() {
                    let have = std::fs::read(&to)?;
                    anyhow::ensure!(
                        dir != "episodes" || have == bytes,
                        "{} differs from the episode of that name already merged",
                        f.display()
                    );
                    continue;
                }
                write_atomic(&to, &bytes)?;
                if dir == "episodes" {
                    episodes += 1;
                }
            }
        }
    }
    super::report::write_report(out)?;
    Ok(episodes)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::eval::corpus::CorpusScene;

    fn question(id: &str) -> Question {
        Question {
            id: id.into(),
            text: format!("Find the chair ({id})"),
            truth: Truth::ObjectReference { target: 1 },
            budget_s: None,
            form: None,
        }
    }

    fn corpus(questions: &[&[&str]]) -> Vec<LoadedScene> {
        questions
            .iter()
            .enumerate()
            .map(|(i, qs)| LoadedScene {
                file: PathBuf::from(format!("c/{i}.json")),
                corpus: CorpusScene {
                    scene: "builtin:flat".into(),
                    source: "hand-written".into(),
                    seed: None,
                    questions: qs.iter().map(|q| question(q)).collect(),
                },
            })
            .collect()
    }

    fn two_arms() -> Vec<Arm> {
        arms::parse_arms("full,no_platform_model").unwrap()
    }

    #[test]
    fn the_list_is_scene_question_arm_repeat_and_arms_share_seeds() {
        let c = corpus(&[&["a-0", "a-1"], &["b-0"]]);
        let specs = plan_episodes(&c, &two_arms(), 2, 7);
        assert_eq!(specs.len(), 3 * 2 * 2);
        let keys: Vec<&str> = specs.iter().map(|s| s.key.as_str()).collect();
        assert_eq!(
            &keys[..5],
            &[
                "a-0__full__r0",
                "a-0__full__r1",
                "a-0__no_platform_model__r0",
                "a-0__no_platform_model__r1",
                "a-1__full__r0"
            ]
        );
        assert_eq!(keys[11], "b-0__no_platform_model__r1");
        for (i, s) in specs.iter().enumerate() {
            assert_eq!(s.index, i);
        }
        // Paired: the same question and repeat have the same seed in every arm.
        assert_eq!(specs[0].seed, specs[2].seed);
        assert_eq!(specs[1].seed, specs[3].seed);
        // ... and differ across repeats, questions and run seeds.
        assert_ne!(specs[0].seed, specs[1].seed);
        assert_ne!(specs[0].seed, specs[4].seed);
        assert_ne!(episode_seed(7, "a-0", 0), episode_seed(8, "a-0", 0));
        // Deterministic: the same inputs, the same seed, whatever the arm list.
        let again = plan_episodes(&c, &arms::parse_arms("naive").unwrap(), 2, 7);
        assert_eq!(again[0].seed, specs[0].seed);
        assert_eq!(again[0].key, "a-0__naive__r0");
    }

    #[test]
    fn fnv_matches_its_published_test_vector() {
        // FNV-1a 64 of "a" is 0xaf63dc4c8601ec8c (the algorithm's reference values).
        assert_eq!(fnv1a(b"a", 0xcbf2_9ce4_8422_2325), 0xaf63_dc4c_8601_ec8c);
        assert_eq!(fnv1a(b"", 0xcbf2_9ce4_8422_2325), 0xcbf2_9ce4_8422_2325);
    }

    #[test]
    fn shards_partition_the_list() {
        let c = corpus(&[&["a-0", "a-1", "a-2"], &["b-0", "b-1"]]);
        let all = plan_episodes(&c, &two_arms(), 1, 0);
        assert_eq!(all.len(), 10);
        let s1 = select_shard(all.clone(), Some("1/3".parse().unwrap()));
        let s2 = select_shard(all.clone(), Some("2/3".parse().unwrap()));
        let s3 = select_shard(all.clone(), Some("3/3".parse().unwrap()));
        let idx = |v: &[EpisodeSpec]| v.iter().map(|e| e.index).collect::<Vec<_>>();
        assert_eq!(idx(&s1), vec![0, 3, 6, 9]);
        assert_eq!(idx(&s2), vec![1, 4, 7]);
        assert_eq!(idx(&s3), vec![2, 5, 8]);
        assert_eq!(select_shard(all.clone(), None).len(), 10);
        for bad in ["0/3", "4/3", "1/0", "x/2", "3", "1/2/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
        assert_eq!("2/8".parse::<Shard>().unwrap(), Shard { k: 2, n: 8 });
    }

    #[test]
    fn finished_episodes_are_skipped_and_half_written_ones_are_not() {
        let out = std::env::temp_dir().join(format!("eval-resume-{}", std::process::id()));
        std::fs::remove_dir_all(&out).ok();
        let c = corpus(&[&["a-0", "a-1"]]);
        let all = plan_episodes(&c, &two_arms(), 1, 0);
        write_atomic(&episode_path(&out, "a-0__full__r0"), b"{}").unwrap();
        // A temporary file of an interrupted write does not count as finished.
        std::fs::write(out.join("episodes").join(".a-1__full__r0.json.tmp-1"), b"{").unwrap();
        let (left, skipped) = pending(all, &out);
        assert_eq!(skipped, 1);
        let keys: Vec<&str> = left.iter().map(|e| e.key.as_str()).collect();
        assert_eq!(
            keys,
            vec![
                "a-0__no_platform_model__r0",
                "a-1__full__r0",
                "a-1__no_platform_model__r0"
            ]
        );
        std::fs::remove_dir_all(&out).ok();
    }

    const TRACE: &str = r#"{"kind":"matcher","stamp_ns":0,"body":{"name":"minilm","model":{"file":"m.onnx","sha256":"00ff"}}}
{"kind":"frame","stamp_ns":0,"body":{"type":"odometry","count":1,"pose":[0.0,0.0,0.0]}}
{"kind":"call","stamp_ns":30000000000,"body":{"tool":"drive_to","arguments":{"target":"obj_1"}}}
{"kind":"pose2d","stamp_ns":30000000000,"body":{"x":2.0,"y":1.0,"theta":0.0}}
{"kind":"frame","stamp_ns":30500000000,"body":{"type":"image"}}
{"kind":"frame","stamp_ns":31000000000,"body":{"type":"odometry","count":20,"pose":[1.0,0.5,0.1]}}
{"kind":"frame","stamp_ns":32000000000,"body":{"type":"odometry","count":20,"pose":[1.9,1.0,0.2]}}
{"kind":"result","stamp_ns":32000000000,"body":{"tool":"drive_to","result":{"status":"moved","pose":{"x":1.9,"y":1.0,"yaw_deg":11.5},"predicted_rest":[2.0,1.0]}}}
{"kind":"result","stamp_ns":33000000000,"body":{"tool":"drive_to","result":{"status":"arrived","pose":{"x":2.3,"y":1.0,"yaw_deg":11.5},"predicted_rest":[2.0,1.4]}}}
{"kind":"marker","stamp_ns":34000000000,"body":{"ns":"chair","id":1,"centre":[2.5,1.0,0.4],"size":[0.5,0.5,0.8],"yaw":1.5707963267948966}}
{"kind":"count","stamp_ns":35000000000,"body":{"count":3}}
{"kind":"frame","stamp_ns":35500000000,"body":{"type":"odo"#;

    #[test]
    fn a_hand_written_trace_gives_the_trajectory_waypoints_settles_and_answers() {
        let d = parse_trace(TRACE).unwrap();
        let m = d.matcher.as_ref().expect("the matcher event");
        assert_eq!(m.to_string(), "minilm (m.onnx, sha256 00ff)");
        assert_eq!(
            d.trajectory,
            vec![
                Sample {
                    t_s: 0.0,
                    x: 0.0,
                    y: 0.0
                },
                Sample {
                    t_s: 31.0,
                    x: 1.0,
                    y: 0.5
                },
                Sample {
                    t_s: 32.0,
                    x: 1.9,
                    y: 1.0
                },
            ]
        );
        assert_eq!(d.waypoints, vec![[2.0, 1.0]]);
        // The `moved` result is not a settle; the arrived one is: 0.3 east, 0.4 south: 0.5 m.
        assert_eq!(d.settles.len(), 1);
        assert_eq!(d.settles[0].predicted, [2.0, 1.4]);
        assert_eq!(d.settles[0].settled, [2.3, 1.0]);
        assert!((d.settles[0].gap_m - 0.5).abs() < 1e-12);
        let m = d.marker.unwrap();
        assert_eq!(m.centre, [2.5, 1.0, 0.4]);
        assert!((m.yaw_deg - 90.0).abs() < 1e-9);
        assert_eq!(d.count, Some(3));
        // The cut-short last line is ignored; platform time runs to the last whole event.
        assert!((d.platform_s - 35.0).abs() < 1e-12);
    }

    #[test]
    fn time_counts_from_a_question_event_and_bad_lines_are_errors() {
        let t = "{\"kind\":\"frame\",\"stamp_ns\":1000000000,\"body\":{\"type\":\"odometry\",\"pose\":[5.0,5.0,0.0]}}\n\
                 {\"kind\":\"question\",\"stamp_ns\":2000000000,\"body\":{\"text\":\"q\"}}\n\
                 {\"kind\":\"frame\",\"stamp_ns\":4500000000,\"body\":{\"type\":\"odometry\",\"pose\":[1.0,2.0,0.0]}}\n";
        let d = parse_trace(t).unwrap();
        assert_eq!(
            d.trajectory,
            vec![Sample {
                t_s: 2.5,
                x: 1.0,
                y: 2.0
            }]
        );
        let bad = "{oops\n{\"kind\":\"count\",\"stamp_ns\":1,\"body\":{\"count\":1}}\n";
        assert_eq!(parse_trace(bad).unwrap_err().line, 1);
        let not_event = "{\"kind\":\"count\"}\n{\"kind\":\"count\",\"stamp_ns\":1}\n";
        assert_eq!(parse_trace(not_event).unwrap_err().line, 1);
    }

    #[test]
    fn a_corridor_keep_out_is_its_segment_widened_and_lengthened() {
        let k = KeepOut::Corridor {
            segment: crate::geometry::Segment2::new(Vec2::new(0.0, 0.0), Vec2::new(2.0, 0.0)),
            half_width_m: 0.5,
        };
        let p = keep_out_polygon(&k);
        let want = [(-0.5, 0.5), (2.5, 0.5), (2.5, -0.5), (-0.5, -0.5)];
        for (got, w) in p.iter().zip(want) {
            assert!(
                (got.x - w.0).abs() < 1e-12 && (got.y - w.1).abs() < 1e-12,
                "{p:?}"
            );
        }
    }

    #[test]
    fn keys_are_file_name_safe() {
        assert_eq!(episode_key("flat/q 1", "full", 3), "flat_q_1__full__r3");
    }
}
