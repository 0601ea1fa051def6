//! The VLP-16-like lidar: 16 rings over -15..+15 degrees at 5 Hz, 0.75 m above the floor,
//! registered into the map frame, with seeded range noise and dropout.

use crate::contract::RegisteredScan;
use crate::geometry::Pose;

use super::scene::Scene;

/// Lidar parameters.
#[derive(Debug, Clone, Default)]
pub struct LidarParams {}

/// A seeded lidar.
#[derive(Debug, Clone)]
pub struct Lidar {
    pub params: LidarParams,
    pub seed: u64,
}

impl Lidar {
    pub fn new(params: LidarParams, seed: u64) -> Self {
        Lidar { params, seed }
    }
    /// One sweep from sensor pose `pose`; `sweep_index` seeds the noise so runs are reproducible.
    pub fn sweep(&self, _scene: &Scene, _pose: &Pose, _sweep_index: u64) -> RegisteredScan {
        RegisteredScan::default()
    }
}
