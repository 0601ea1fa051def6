//! The importer for the challenge's `object_list.txt`.
/// Arguments of `sim import`.
#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
}

pub fn run(_args: &ImportArgs) -> anyhow::Result<()> {
    anyhow::bail!("sim import is not built yet")
}
