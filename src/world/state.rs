//! The server's belief state, built from the platform's frames alone: pose history, the
//! accumulated scan, the latest terrain map, the traversable area, the latest camera image, and the
//! object graph. [`WorldState::ingest`] folds in one [`SensorFrame`]; everything else reads.

use std::collections::VecDeque;

use crate::contract::{Image, SensorFrame, SensorPayload, TerrainMap};
use crate::geometry::{Pose, Vec2, wrap_angle};

use super::graph::{FusionParams, ObjectGraph};
use super::scan_map::{ScanMap, ScanMapParams};
use super::traversable::TraversableMap;

/// Bounds of the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateParams {
    /// Pose history kept (ns of platform time). Images are matched to poses by stamp; 120 s is ample.
    pub pose_history_ns: u64,
    pub scan: ScanMapParams,
    pub fusion: FusionParams,
    /// Cell edge of the traversable index (m).
    pub traversable_cell_m: f64,
    /// Registered sweeps kept as they arrived (ns of platform time), so the perception process can
    /// lift a detection with the returns seen from about where the image was taken (what is visible
    /// from there) rather than the whole accumulated map, which holds what the object occludes too.
    pub sweep_history_ns: u64,
}

impl Default for StateParams {
    fn default() -> Self {
        Self {
            pose_history_ns: 120_000_000_000,
            scan: ScanMapParams::default(),
            fusion: FusionParams::default(),
            traversable_cell_m: 0.25,
            sweep_history_ns: 10_000_000_000,
        }
    }
}

/// A camera image with the pose it was taken from.
#[derive(Debug, Clone, PartialEq)]
pub struct StampedImage {
    pub stamp_ns: u64,
    pub pose: Pose,
    pub image: Image,
}

/// Counts of what has been received, for refusals ("no scan yet") and diagnostics.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Received {
    pub odometry: u64,
    pub scans: u64,
    pub terrain: u64,
    pub traversable: u64,
    pub images: u64,
}

/// What the server believes.
#[derive(Debug, Clone)]
pub struct WorldState {
    params: StateParams,
    poses: VecDeque<(u64, Pose)>,
    pub scan_map: ScanMap,
    pub terrain: Option<(u64, TerrainMap)>,
    pub traversable: TraversableMap,
    traversable_signature: Option<(usize, [u32; 4])>,
    pub image: Option<StampedImage>,
    pub graph: ObjectGraph,
    pub received: Received,
    /// Recent registered sweeps by stamp (`StateParams::sweep_history_ns`).
    sweeps: VecDeque<(u64, Vec<[f32; 3]>)>,
}

impl WorldState {
    pub fn new(params: StateParams) -> Self {
        Self {
            params,
            poses: VecDeque::new(),
            scan_map: ScanMap::new(params.scan),
            terrain: None,
            traversable: TraversableMap::default(),
            traversable_signature: None,
            image: None,
            graph: ObjectGraph::new(params.fusion),
            received: Received::default(),
            sweeps: VecDeque::new(),
        }
    }

    /// The sweeps stamped within `[from_ns, to_ns]`, as one indexed map (voxel-deduplicated).
    pub fn sweeps_map(&self, from_ns: u64, to_ns: u64) -> ScanMap {
        let mut m = ScanMap::new(self.params.scan);
        for (_, pts) in self
            .sweeps
            .iter()
            .filter(|(s, _)| *s >= from_ns && *s <= to_ns)
        {
            m.extend(pts.iter().copied());
        }
        m
    }

    /// Fold in one frame.
    pub fn ingest(&mut self, frame: SensorFrame) {
        match frame.payload {
            SensorPayload::Odometry(o) => {
                self.received.odometry += 1;
                self.push_pose(frame.stamp_ns, o.pose);
            }
            SensorPayload::Scan(scan) => {
                self.received.scans += 1;
                let pts: Vec<[f32; 3]> = scan.points.iter().map(|p| [p.x, p.y, p.z]).collect();
                self.scan_map.extend(pts.iter().copied());
                self.sweeps.push_back((frame.stamp_ns, pts));
                while self.sweeps.front().is_some_and(|(s, _)| {
                    frame.stamp_ns.saturating_sub(*s) > self.params.sweep_history_ns
                }) {
                    self.sweeps.pop_front();
                }
            }
            SensorPayload::Terrain(t) => {
                self.received.terrain += 1;
                self.terrain = Some((frame.stamp_ns, t));
            }
            SensorPayload::Traversable(t) => {
                self.received.traversable += 1;
                // The platform republishes the same area every second: re-index only on change.
                let sig = (
                    t.points.len(),
                    [
                        t.points.first().map_or(0, |p| p.x.to_bits()),
                        t.points.first().map_or(0, |p| p.y.to_bits()),
                        t.points.last().map_or(0, |p| p.x.to_bits()),
                        t.points.last().map_or(0, |p| p.y.to_bits()),
                    ],
                );
                if self.traversable_signature != Some(sig) {
                    self.traversable_signature = Some(sig);
                    self.traversable = TraversableMap::new(
                        t.points.iter().map(|p| Vec2::new(p.x as f64, p.y as f64)),
                        self.params.traversable_cell_m,
                    );
                }
            }
            SensorPayload::Image(image) => {
                self.received.images += 1;
                self.image = Some(StampedImage {
                    stamp_ns: frame.stamp_ns,
                    pose: frame.pose,
                    image,
                });
            }
        }
    }

    fn push_pose(&mut self, stamp_ns: u64, pose: Pose) {
        if self.poses.back().is_some_and(|(s, _)| *s > stamp_ns) {
            return; // out of order: odometry is monotone on every platform we know
        }
        self.poses.push_back((stamp_ns, pose));
        while self
            .poses
            .front()
            .is_some_and(|(s, _)| stamp_ns - s > self.params.pose_history_ns)
        {
            self.poses.pop_front();
        }
    }

    /// The newest pose.
    pub fn pose(&self) -> Option<(u64, Pose)> {
        self.poses.back().copied()
    }

    /// The pose at `stamp_ns`: exact when odometry has that stamp (the challenge stamps images with
    /// the odometry stamp of the rendering pose), else interpolated between neighbours, else the
    /// nearest end of the history.
    pub fn pose_at(&self, stamp_ns: u64) -> Option<Pose> {
        let i = self.poses.partition_point(|(s, _)| *s < stamp_ns);
        match (
            i.checked_sub(1).and_then(|j| self.poses.get(j)),
            self.poses.get(i),
        ) {
            (_, Some((s, p))) if *s == stamp_ns => Some(*p),
            (Some((s0, p0)), Some((s1, p1))) => {
                let t = (stamp_ns - s0) as f64 / (s1 - s0) as f64;
                let dyaw = wrap_angle(p1.yaw_rad - p0.yaw_rad);
                Some(Pose::new(
                    p0.x + (p1.x - p0.x) * t,
                    p0.y + (p1.y - p0.y) * t,
                    p0.z + (p1.z - p0.z) * t,
                    wrap_angle(p0.yaw_rad + dyaw * t),
                ))
            }
            (Some((_, p)), None) | (None, Some((_, p))) => Some(*p),
            (None, None) => None,
        }
    }

    /// Poses between two stamps (inclusive), for trajectory checks.
    pub fn poses_between(&self, from_ns: u64, to_ns: u64) -> impl Iterator<Item = &(u64, Pose)> {
        self.poses
            .iter()
            .filter(move |(s, _)| *s >= from_ns && *s <= to_ns)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::Odometry;

    fn odo(stamp_ns: u64, x: f64, yaw: f64) -> SensorFrame {
        let pose = Pose::new(x, 0.0, 0.75, yaw);
        SensorFrame {
            stamp_ns,
            pose,
            payload: SensorPayload::Odometry(Odometry {
                pose,
                speed_mps: 0.0,
                yaw_rate_rps: 0.0,
            }),
        }
    }

    #[test]
    fn pose_lookup_is_exact_at_stamps_and_interpolates_between() {
        let mut w = WorldState::new(StateParams::default());
        assert_eq!(w.pose_at(5), None);
        w.ingest(odo(0, 0.0, 3.0));
        w.ingest(odo(10, 1.0, -3.0));
        assert_eq!(w.pose_at(10).map(|p| p.x), Some(1.0));
        let mid = w.pose_at(5).expect("pose");
        assert!((mid.x - 0.5).abs() < 1e-12);
        // Yaw interpolates the short way round the circle.
        assert!(mid.yaw_rad.abs() > 3.1, "{}", mid.yaw_rad);
        assert_eq!(w.pose_at(99).map(|p| p.x), Some(1.0));
        assert_eq!(w.received.odometry, 2);
    }
}
