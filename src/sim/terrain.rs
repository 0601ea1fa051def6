//! Terrain analysis as the challenge's `terrainAnalysis` makes `/terrain_map`.

use crate::contract::{RegisteredScan, TerrainMap};
use crate::geometry::Pose;

/// Terrain analysis parameters (launch values).
#[derive(Debug, Clone, Default)]
pub struct TerrainParams {}

/// The rolling terrain state.
#[derive(Debug, Clone, Default)]
pub struct TerrainAnalysis {}

impl TerrainAnalysis {
    pub fn new(_params: TerrainParams) -> Self {
        TerrainAnalysis {}
    }
    /// Fold in one registered scan taken at `pose` and return the new terrain map.
    pub fn update(&mut self, _scan: &RegisteredScan, _pose: &Pose, _stamp_ns: u64) -> TerrainMap {
        TerrainMap::default()
    }
}
