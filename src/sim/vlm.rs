//! The simulated VLM: an OpenAI-compatible chat-completions server on 127.0.0.1.
/// Arguments of `sim vlm`.
#[derive(clap::Args, Debug)]
pub struct VlmArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
}

pub fn run(_args: &VlmArgs) -> anyhow::Result<()> {
    anyhow::bail!("sim vlm is not built yet")
}
