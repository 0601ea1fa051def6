//! Pure geometric primitives that every part of the server shares: vectors, poses, oriented boxes,
//! footprint distances, 3D IoU, the camera models, and the metric definitions of
//! `../shared/ARCHITECTURE.md` ("Metric definitions"). Nothing here does IO or keeps state.
//!
//! The domain types are the crate's own (f64, yaw-only); nalgebra (frames) and parry2d/3d-f64
//! (shape queries) come in through one conversion module, `convert`. Imports run one way:
//! `vec` <- `camera`; `vec` <- `obb` <- `iou`; `obb` <- `convert` <- `metric` (whose footprint gap
//! is parry2d's).
//!
//! Frames follow the challenge: `map` is x forward at spawn, y left, z up; the `sensor` frame is the
//! lidar at 0.75 m above the floor, yaw-only relative to `map` (roll and pitch are 0 on the platform).
//!
//! ```
//! use embodied_nav_mcp::geometry::{OrientedBox, Vec3, footprint_distance};
//! let table = OrientedBox::new(Vec3::new(2.0, 0.0, 0.4), Vec3::new(1.2, 0.6, 0.8), 0.0);
//! assert!((footprint_distance(0.0, 0.0, &table) - 1.4).abs() < 1e-9);
//! ```

pub mod camera;
mod convert;
mod iou;
pub mod metric;
mod obb;
pub mod order;
mod vec;
pub mod voxel;

pub use camera::Bearing;
pub use iou::{intersection_volume, iou_3d};
pub use metric::{
    KeepOut, Passage, Segment2, footprint_distance, footprint_gap_m, footprints_overlap,
    object_distance, passage_segment,
};
pub use obb::{OrientedBox, ViewExtent, complete_box, fit_box, fit_box_trimmed};
pub use vec::{Pose, Vec2, Vec3, wrap_angle};
