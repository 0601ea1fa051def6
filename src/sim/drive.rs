//! `sim drive`: send waypoints to the simulated robot and report its resting poses.
/// Arguments of `sim drive`.
#[derive(clap::Args, Debug)]
pub struct DriveArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
}

pub fn run(_args: &DriveArgs) -> anyhow::Result<()> {
    anyhow::bail!("sim drive is not built yet")
}
