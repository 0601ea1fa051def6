//! `embodied-nav-mcp sim ...` and the simulator's benchmarks. Each subcommand's arguments live with
//! the module that implements it.

use clap::{Args, Subcommand};

use super::{drive, generate, import, render, topdown, vlm};

#[derive(Subcommand)]
pub enum SimCommand {
    /// Convert a challenge `object_list.txt` (and optional attribute CSV) into a scene JSON.
    Import(import::ImportArgs),
    /// Make a scene procedurally, deterministically from a seed.
    Generate(generate::GenerateArgs),
    /// Render the 360 camera image at a sensor pose.
    Render(render::RenderArgs),
    /// Draw a top-down map: boxes, traversable area, and optionally a trajectory.
    Topdown(topdown::TopdownArgs),
    /// Send waypoints to the simulated robot and report where it came to rest.
    Drive(drive::DriveArgs),
    /// Serve the simulated VLM on 127.0.0.1 for a scene (prints its address on stderr).
    Vlm(vlm::VlmArgs),
}

pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::Import(a) => import::run(&a),
        SimCommand::Generate(a) => generate::run(&a),
        SimCommand::Render(a) => render::run(&a),
        SimCommand::Topdown(a) => topdown::run(&a),
        SimCommand::Drive(a) => drive::run(&a),
        SimCommand::Vlm(a) => vlm::run(&a),
    }
}

/// Arguments of `bench`.
#[derive(Args)]
pub struct BenchArgs {
    /// Scene to measure on (defaults to the largest fixture scene).
    #[arg(long)]
    pub scene: Option<std::path::PathBuf>,
    /// Repetitions per figure.
    #[arg(long, default_value_t = 20)]
    pub reps: usize,
    /// Skip the 10-minute episode (the slowest figure).
    #[arg(long)]
    pub skip_episode: bool,
    /// Only the server's figures (ground, cone query, MCP round trip).
    #[arg(long)]
    pub server_only: bool,
}

pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    super::bench::run(&args)
}
