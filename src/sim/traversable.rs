//! The traversable area: floor points farther than the clearance from every obstacle footprint.

use crate::contract::TraversableArea;

use super::scene::Scene;

/// Compute the traversable area of a scene.
pub fn compute(_scene: &Scene, _clearance_m: f64, _resolution_m: f64) -> TraversableArea {
    TraversableArea::default()
}
