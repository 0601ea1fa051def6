//! The 360 camera: 1920x640 equirectangular images in the challenge's projection.

use crate::contract::Image;
use crate::geometry::Pose;

use super::palette::Palette;
use super::scene::Scene;

/// Render the camera image seen from sensor pose `pose` (the camera sits 0.235 m above it).
pub fn render_panorama(_scene: &Scene, _palette: &Palette, _pose: &Pose) -> Image {
    Image {
        width: 1920,
        height: 640,
        rgb: vec![0; 1920 * 640 * 3],
    }
}
/// Arguments of `sim render`.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
}

pub fn run(_args: &RenderArgs) -> anyhow::Result<()> {
    anyhow::bail!("sim render is not built yet")
}
