//! Top-down maps of a scene: boxes, traversable area, trajectories.
/// Arguments of `sim topdown`.
#[derive(clap::Args, Debug)]
pub struct TopdownArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
}

pub fn run(_args: &TopdownArgs) -> anyhow::Result<()> {
    anyhow::bail!("sim topdown is not built yet")
}
