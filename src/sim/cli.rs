//! `embodied-nav-mcp sim ...`. Each subcommand's arguments live with the module that implements it;
//! `sim import`'s few lines of glue (read the files, import, save) live here, so that the importer
//! stays a parser that the scene loader can use without a cycle. `bench` is [`super::bench`]'s.

use anyhow::Context;
use clap::Subcommand;

use super::import::{ImportArgs, ImportError, import_object_list};
use super::scene_io::{SceneError, save_scene};
use super::{drive, generate, render, ros, topdown, vlm};

#[derive(Subcommand)]
pub enum SimCommand {
    /// Convert a challenge `object_list.txt` (and optional attribute CSV) into a scene JSON.
    Import(ImportArgs),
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
    /// Run the simulator as a ROS 2 node (the challenge's topics over DDS, loopback only).
    Ros(ros::RosArgs),
}

pub fn run(cmd: SimCommand) -> anyhow::Result<()> {
    match cmd {
        SimCommand::Import(a) => import(&a),
        SimCommand::Generate(a) => generate::run(&a),
        SimCommand::Render(a) => render::run(&a),
        SimCommand::Topdown(a) => topdown::run(&a),
        SimCommand::Drive(a) => drive::run(&a),
        SimCommand::Vlm(a) => vlm::run(&a),
        SimCommand::Ros(a) => ros::run(&a),
    }
}

/// `sim import`: the list (and attribute file) in, a scene JSON out.
fn import(args: &ImportArgs) -> anyhow::Result<()> {
    let path = &args.object_list;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    let attributes = match &args.attributes {
        Some(p) => Some(
            std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?,
        ),
        None => None,
    };
    let name = args.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "imported".into())
    });
    let scene = import_object_list(&text, attributes.as_deref(), &name).map_err(|source| {
        let shown = match (&source, &args.attributes) {
            (ImportError::Attributes { .. }, Some(a)) => a.display().to_string(),
            _ => path.display().to_string(),
        };
        SceneError::Import {
            path: shown,
            source,
        }
    })?;
    save_scene(&args.out, &scene)?;
    tracing::info!(
        objects = scene.objects.len(),
        structures = scene.structures.len(),
        out = %args.out.display(),
        "imported scene"
    );
    Ok(())
}
