//! `embodied-nav-mcp sim ...`. Each subcommand's arguments live with the module that implements it;
//! `sim import`'s few lines of glue (read the files, import, save) live here, so that the importer
//! stays a parser that the scene loader can use without a cycle. `bench` is [`super::bench`]'s.

use anyhow::Context;
use clap::Subcommand;

use super::import::{ImportArgs, ImportError, InputFormat, apply_spawn, import_as};
use super::scene_io::{SceneError, save_scene};
use super::{drive, generate, render, ros, topdown, vlm};

#[derive(Subcommand)]
pub enum SimCommand {
    /// Convert a challenge `object_list.txt` or a VLA-3D object CSV (and optional attribute CSV)
    /// into a scene JSON.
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

/// `sim import`: the list (and attribute file) in, a scene JSON out. A `.csv` path, or a text whose
/// header names the VLA-3D box columns, is read as a VLA-3D object CSV. Warnings go to the log
/// (stderr), with a summary line; the spawn is set as `--spawn` asks and reported.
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
    let is_csv = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
        || super::import::vla3d::looks_like_vla3d(&text);
    let format = if is_csv {
        InputFormat::Vla3dCsv
    } else {
        InputFormat::ObjectList
    };
    let mut imported =
        import_as(format, &text, attributes.as_deref(), &name).map_err(|source| {
            let shown = match (&source, &args.attributes) {
                (ImportError::Attributes { .. }, Some(a)) => a.display().to_string(),
                _ => path.display().to_string(),
            };
            SceneError::Import {
                path: shown,
                source,
            }
        })?;
    let report = apply_spawn(&mut imported.scene, args.spawn)
        .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let sentence = report.sentence();
    if !report.spawn_on_free_floor {
        tracing::warn!("{sentence}; try --spawn auto");
    } else {
        tracing::info!("{sentence}");
    }
    if let Some(d) = imported.scene.description.as_mut() {
        d.push(' ');
        d.push_str(&sentence);
        d.push('.');
    }
    let scene = &imported.scene;
    save_scene(&args.out, scene)?;
    tracing::info!(
        objects = scene.objects.len(),
        structures = scene.structures.len(),
        warnings = imported.warnings.len(),
        dropped = imported.dropped,
        out = %args.out.display(),
        "imported scene"
    );
    Ok(())
}
