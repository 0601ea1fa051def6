//! Procedural scene generator.
/// Arguments of `sim generate`.
#[derive(clap::Args, Debug)]
pub struct GenerateArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
}

pub fn run(_args: &GenerateArgs) -> anyhow::Result<()> {
    anyhow::bail!("sim generate is not built yet")
}
