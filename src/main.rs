//! The `embodied-nav-mcp` command line. stdout is reserved for the MCP channel of `serve`; every
//! log line goes to stderr through `tracing`. This file is the wiring: the only place besides
//! `eval/` that names the simulator (ARCHITECTURE invariant 6).

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use clap::{Args, Parser, Subcommand};

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::contract::Platform;
use embodied_nav_mcp::mcp::server::NavServer;
use embodied_nav_mcp::nav::trace::Trace;
use embodied_nav_mcp::perception::vlm_client::VlmClient;
use embodied_nav_mcp::platform::record::{Recorder, RecordingPlatform, TRACE_TOPIC};
use embodied_nav_mcp::platform::replay::{ReplayPacing, ReplayPlatform};
use embodied_nav_mcp::platform::ros2::RosPlatform;
use embodied_nav_mcp::{eval, sim};

#[derive(Parser)]
#[command(
    name = "embodied-nav-mcp",
    version,
    about = "MCP tool server for vision-language robot navigation, with an embedded simulator of the CMU VLA challenge platform"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Serve the ten tools over MCP on stdio (stdout is the MCP channel).
    Serve(ServeArgs),
    /// Run a scripted session against `serve --sim` and print it as a model would see it.
    Demo(eval::demo::DemoArgs),
    /// Write every tool's input and output JSON Schema to a folder (default `schemas/`).
    Schemas(SchemasArgs),
    /// The simulated challenge platform: import, generate, render, top-down maps, drive.
    #[command(subcommand)]
    Sim(sim::cli::SimCommand),
    /// Benchmarks that print figures (render, lidar sweep, terrain update, episode).
    Bench(sim::bench::BenchArgs),
    /// Evaluate: run a corpus's questions with an agent and arms, and report (`eval --help`).
    Eval(eval::cli::EvalArgs),
}

#[derive(Args)]
#[command(after_long_help = Config::help_text())]
struct ServeArgs {
    /// Run on the embedded simulator with this scene (a scene JSON or a challenge object_list.txt).
    #[arg(long, value_name = "SCENE", conflicts_with_all = ["ros", "replay"])]
    sim: Option<PathBuf>,
    /// Run on the robot through ROS 2 (the challenge's topics, `[ros]` in the config; the DDS
    /// participant stays on 127.0.0.1 unless `[ros] interfaces` names others).
    #[arg(long, conflicts_with = "replay")]
    ros: bool,
    /// Replay a recording: a rosbag2 folder with MCAP storage, or a bare `.mcap` file. Motion tools
    /// refuse (`platform_read_only`); ground, the comparatives and publish work.
    #[arg(long, value_name = "BAG")]
    replay: Option<PathBuf>,
    /// With --replay: play at N times the recorded speed (default 1: as recorded).
    #[arg(
        long,
        value_name = "N",
        requires = "replay",
        conflicts_with = "lockstep"
    )]
    rate: Option<f64>,
    /// With --replay: time moves only while tools wait, as on the simulator (reproducible runs).
    #[arg(long, requires = "replay")]
    lockstep: bool,
    /// Record the run to this MCAP file (ROS 2 profile): sensor topics (decimated as `[record]`
    /// says), every waypoint, marker and count, and each tool call with its result.
    #[arg(long, value_name = "FILE")]
    record: Option<PathBuf>,
    /// Configuration file (TOML); `serve --help` lists every field with its default.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Write a JSON-lines trace of frames, tool calls, results and everything sent.
    #[arg(long, value_name = "FILE")]
    trace: Option<PathBuf>,
    /// The question this session answers (served as nav://question). On ROS, a question on
    /// `/challenge_question` replaces it and starts a new question.
    #[arg(long)]
    question: Option<String>,
    /// Seed of the simulator's noise and of the simulated VLM.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Turn the simulated VLM's imperfections off (exact boxes, no misses).
    #[arg(long)]
    exact_vlm: bool,
    /// Platform time charged before every tool call, seconds (overrides `[budget] think_time_s`;
    /// on the simulator the default is the paper's ~30 s a step).
    #[arg(long, value_name = "SECONDS")]
    think_time: Option<f64>,
    /// Turn the simulated detector's imperfections off (scores 1, no misses or confusions).
    #[arg(long)]
    exact_detector: bool,
    /// Ground with the VLM at this base URL (config [vlm] dialect, model, key): with --sim instead
    /// of the simulated one (a real model looking at rendered faces); with --ros or --replay instead
    /// of `[vlm] base_url`.
    #[arg(long, value_name = "URL")]
    vlm_base_url: Option<String>,
    /// With --ros or --replay: ground with the simulated VLM of this scene (for the simulator's own
    /// ROS node, `sim ros`, and its recordings).
    #[arg(long, value_name = "SCENE", conflicts_with_all = ["sim", "vlm_base_url"])]
    vlm_scene: Option<PathBuf>,
    /// With --sim: let platform time run at most FACTOR times faster than wall time (1: real time)
    /// instead of in lockstep; the frames are the same, only slower to come.
    #[arg(long, value_name = "FACTOR")]
    realtime: Option<f64>,
}

#[derive(Args)]
struct SchemasArgs {
    #[arg(long, default_value = "schemas")]
    out: PathBuf,
}

fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let mut config = match &args.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    // The one environment read: the VLM key, model files and ROS domain the file left unset.
    config.fill_from_env();
    if let Some(t) = args.think_time {
        anyhow::ensure!(
            t.is_finite() && t >= 0.0,
            "--think-time must be a non-negative number of seconds"
        );
        config.budget.think_time_s = Some(t);
    }
    if args.sim.is_some() {
        // The model's latency in platform time: the paper's ~30 s a step, unless configured.
        config
            .budget
            .think_time_s
            .get_or_insert(embodied_nav_mcp::config::SIM_THINK_TIME_S);
    }
    if args.sim.is_none() && !args.ros && args.replay.is_none() {
        anyhow::bail!(
            "choose a platform: --sim SCENE (the embedded simulator), --ros or --replay BAG"
        );
    }
    let pacing = match (args.lockstep, args.rate) {
        (true, _) => ReplayPacing::Lockstep,
        (false, Some(rate)) => {
            anyhow::ensure!(
                rate.is_finite() && rate > 0.0,
                "--rate must be a positive number"
            );
            ReplayPacing::Recorded { rate }
        }
        (false, None) => ReplayPacing::Recorded { rate: 1.0 },
    };
    // The scene of the simulated VLM (and of the simulator, with --sim).
    let vlm_scene = match args.sim.as_ref().or(args.vlm_scene.as_ref()) {
        Some(p) => Some(sim::scene_io::load_scene(p)?),
        None => None,
    };
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()?;
    runtime.block_on(async move {
        // The simulated VLM on loopback, reached through the same HTTP client a real VLM is.
        let vlm_params = sim::vlm::VlmParams {
            seed: args.seed,
            imperfections: !args.exact_vlm,
            face_fov_rad: config.faces.fov_rad,
            ..sim::vlm::VlmParams::default()
        };
        let (sim_vlm, client_config) = match (&args.vlm_base_url, &vlm_scene) {
            (Some(url), _) => (None, config.vlm.client_config(url)),
            (None, Some(scene)) => {
                let vlm = sim::vlm::SimVlm::start(scene.clone(), vlm_params)
                    .context("starting the simulated VLM")?;
                let c = config.vlm.client_config(&vlm.base_url());
                // The simulated VLM decodes exact palette colours: it reads PNG only.
                c.require_png().context("the simulated VLM")?;
                (Some(vlm), c)
            }
            (None, None) => (None, config.vlm.client_config(&config.vlm.base_url)),
        };
        let client = VlmClient::new(client_config)?;
        let recorder = match &args.record {
            Some(p) => Some(
                Recorder::create(p, &config.record)
                    .with_context(|| format!("creating the recording {}", p.display()))?,
            ),
            None => None,
        };
        let mut trace = match &args.trace {
            Some(p) => Some(
                Trace::create(p).with_context(|| format!("creating trace file {}", p.display()))?,
            ),
            None => None,
        };
        if let Some(r) = &recorder {
            let r = r.clone();
            let tap: embodied_nav_mcp::nav::trace::TraceTap =
                Box::new(move |_, stamp_ns, event| r.json(TRACE_TOPIC, stamp_ns, event));
            trace = Some(match trace {
                Some(t) => t.with_tap(tap),
                None => Trace::tap_only(tap),
            });
        }
        let ros = config.ros.clone();
        let navigator = if args.sim.is_some() {
            // --sim's scene, loaded once above for the simulated VLM too.
            let scene = vlm_scene.clone().context("the --sim scene")?;
            let mut wiring = eval::wiring::SimSession::new(args.seed);
            wiring.world.pacing = match args.realtime {
                Some(factor) => sim::world::Pacing::RealTime { factor },
                None => sim::world::Pacing::Lockstep,
            };
            wiring.trace = trace;
            // The simulator records what crosses its platform boundary.
            wiring.recorder = recorder.clone().map(|r| (r, ros.clone()));
            if args.exact_detector {
                wiring.detector = sim::detector::PaletteDetectorParams::exact();
            }
            let model = embodied_nav_mcp::motion::controller_model(&config.motion);
            wiring.build(scene, config, model)?
        } else if let Some(bag) = &args.replay {
            let mut platform: Box<dyn Platform> = Box::new(
                ReplayPlatform::open(bag, &ros, pacing)
                    .with_context(|| format!("opening the recording {}", bag.display()))?,
            );
            if let Some(r) = &recorder {
                platform = Box::new(RecordingPlatform::new(platform, r.clone(), &ros));
            }
            eval::wiring::live_navigator(config, platform, trace)?
        } else {
            // --ros: the platform records what it receives and sends itself (at receipt).
            let platform =
                RosPlatform::connect(&ros, recorder.clone()).context("joining the ROS 2 graph")?;
            eval::wiring::live_navigator(config, Box::new(platform), trace)?
        };
        let server = NavServer::new(navigator, Arc::new(client), args.question.clone());
        let served = embodied_nav_mcp::mcp::serve_stdio(server).await;
        if let Some(r) = &recorder {
            r.finish().context("finishing the recording")?;
        }
        served?;
        drop(sim_vlm);
        Ok(())
    })
}

/// The simulator's figures, then the server's (on the flat: it has chairs in view at the spawn).
/// The scenes are compiled in, so an installed binary runs this from any directory.
fn bench(args: sim::bench::BenchArgs) -> anyhow::Result<()> {
    if !args.server_only {
        sim::bench::run(&args)?;
    }
    let builtin = |name: &str| {
        sim::builtin::BuiltinScene::named(name)
            .ok_or_else(|| anyhow::anyhow!("no built-in scene {name}"))
    };
    let flat = builtin("flat")?;
    let scene = flat.scene()?;
    let v = eval::bench::run(&scene, flat.json, 20)?;
    let motion = eval::motion_bench::bench_motion(&scene, 20);
    // The perception frame at the apartment's busiest viewpoint (issue #5: 30 detections), detector
    // answers replayed.
    let perception = eval::perception_bench::perception_tick(&builtin("apartment")?.scene()?, 15)?;
    println!(
        "{}",
        serde_json::json!({ "server": v, "motion": motion, "perception": perception })
    );
    Ok(())
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(false)
        .with_env_filter(
            embodied_nav_mcp::config::log_filter_from_env()
                .and_then(|f| tracing_subscriber::EnvFilter::try_new(f).ok())
                .unwrap_or_else(|| {
                    tracing_subscriber::EnvFilter::new("info,rustdds=off,ros2_client=warn")
                }),
        )
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Serve(args) => serve(args),
        Command::Demo(args) => eval::demo::run(&args),
        Command::Schemas(args) => embodied_nav_mcp::mcp::schemas::write_all(&args.out).map(|n| {
            eprintln!("wrote {n} schema files to {}", args.out.display());
        }),
        Command::Sim(cmd) => sim::cli::run(cmd),
        Command::Bench(args) => bench(args),
        Command::Eval(args) => eval::cli::run(args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
