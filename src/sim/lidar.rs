//! The VLP-16-like lidar: 16 rings evenly over -15..+15 degrees at 5 Hz, at the sensor pose (0.75 m
//! above the floor on the platform), registered into the map frame, with seeded range noise and
//! dropout.
//!
//! The Unity simulator's lidar model is not documented; the Habitat variant of the challenge uses a
//! Velodyne VLP-16 at 5 Hz (cmu-platform.md 1.1 and 1.4), so this one imitates a VLP-16. A sweep
//! casts one ray per (azimuth, ring) through [`super::raycast`], keeps the nearest hit within
//! `max_range_m`, adds Gaussian range noise and drops a fraction of the returns. The output is
//! `/registered_scan`: points in **map coordinates**, ordered ring by ring (ring 0 lowest), azimuth
//! rising from the sensor's forward direction, and **intensity = ring index** (0..15) as a float.
//!
//! The noise of sweep `k` comes from a `ChaCha8Rng` seeded with the lidar's seed on stream `k`, so
//! a sweep is reproducible from (scene, pose, seed, sweep index) alone (ARCHITECTURE invariant 8).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

use crate::contract::{PointXyzi, RegisteredScan};
use crate::geometry::Pose;

use super::raycast::{AngularRaster, RasterError, RayHit, RayOrigin, Surface, cast};
use super::scene::Scene;

/// Height of the sensor above the floor on the platform (`vehicleHeight 0.75`).
pub const SENSOR_HEIGHT_M: f64 = 0.75;

/// Lidar parameters; the defaults are a VLP-16 on the challenge robot.
#[derive(Debug, Clone, PartialEq)]
pub struct LidarParams {
    /// Number of rings (VLP-16: 16).
    pub rings: u32,
    /// Elevation of the lowest ring, degrees (VLP-16: -15).
    pub elevation_min_deg: f64,
    /// Elevation of the highest ring, degrees (VLP-16: +15); rings are evenly spaced between.
    pub elevation_max_deg: f64,
    /// Horizontal angular resolution, degrees (0.2: 1800 azimuths a ring, 28.8k rays a sweep; the
    /// VLP-16 gives 0.1-0.4 depending on its spin rate). The nearest value that divides the circle
    /// evenly is used.
    pub horizontal_resolution_deg: f64,
    /// Sweep rate, Hz (`/registered_scan` at 5 Hz; VLP-16 plugin `hz="5"`).
    pub rate_hz: f64,
    /// Returns farther than this are not reported (VLP-16: 100 m).
    pub max_range_m: f64,
    /// Standard deviation of the Gaussian range noise, metres (VLP-16 accuracy +-3 cm); 0 turns
    /// the noise off.
    pub range_noise_sigma_m: f64,
    /// Probability that a return is dropped (dark or specular surfaces); 0 turns dropout off.
    pub dropout_probability: f64,
}

impl Default for LidarParams {
    fn default() -> Self {
        Self {
            rings: 16,
            elevation_min_deg: -15.0,
            elevation_max_deg: 15.0,
            horizontal_resolution_deg: 0.2,
            rate_hz: 5.0,
            max_range_m: 100.0,
            range_noise_sigma_m: 0.02,
            dropout_probability: 0.02,
        }
    }
}

impl LidarParams {
    /// The same lidar without noise or dropout (exact ranges).
    pub fn noiseless(self) -> Self {
        Self {
            range_noise_sigma_m: 0.0,
            dropout_probability: 0.0,
            ..self
        }
    }
    /// Azimuths a ring: the nearest whole number to 360 / resolution (at least 1).
    pub fn azimuth_count(&self) -> usize {
        let n = (360.0 / self.horizontal_resolution_deg).round();
        if n.is_finite() && n >= 1.0 {
            n as usize
        } else {
            1
        }
    }
    /// Elevation of each ring, radians, lowest first.
    pub fn ring_elevations_rad(&self) -> Vec<f64> {
        let n = self.rings.max(1);
        (0..n)
            .map(|k| {
                let f = if n == 1 {
                    0.5
                } else {
                    k as f64 / (n - 1) as f64
                };
                (self.elevation_min_deg + f * (self.elevation_max_deg - self.elevation_min_deg))
                    .to_radians()
            })
            .collect()
    }
    /// Time between sweeps, nanoseconds.
    pub fn period_ns(&self) -> u64 {
        (1e9 / self.rate_hz).round() as u64
    }
}

/// A seeded lidar.
#[derive(Debug, Clone)]
pub struct Lidar {
    pub params: LidarParams,
    pub seed: u64,
    /// `None` when the parameters do not describe a valid raster (see [`Lidar::try_new`]); such a
    /// lidar returns empty sweeps.
    raster: Option<AngularRaster>,
}

impl Lidar {
    /// A lidar; parameters that make no raster (no rings, rings steeper than 89 degrees, equal
    /// ring elevations) give a lidar that returns empty sweeps, with a warning in the log.
    pub fn new(params: LidarParams, seed: u64) -> Self {
        match Self::try_new(params.clone(), seed) {
            Ok(l) => l,
            Err(e) => {
                tracing::warn!("lidar parameters {params:?} make no raster: {e}");
                Lidar {
                    params,
                    seed,
                    raster: None,
                }
            }
        }
    }
    /// A lidar, or why its parameters make no raster.
    pub fn try_new(params: LidarParams, seed: u64) -> Result<Self, RasterError> {
        let n = params.azimuth_count();
        let raster = AngularRaster::new(
            0.0,
            std::f64::consts::TAU / n as f64,
            n,
            params.ring_elevations_rad(),
        )?;
        Ok(Lidar {
            params,
            seed,
            raster: Some(raster),
        })
    }
    /// One sweep from sensor pose `pose`; `sweep_index` seeds the noise so runs are reproducible.
    pub fn sweep(&self, scene: &Scene, pose: &Pose, sweep_index: u64) -> RegisteredScan {
        self.returns(&self.cast(scene, pose), pose, sweep_index)
    }

    /// The noiseless part of a sweep: the nearest hit of every ray from `pose`, row-major (empty for
    /// a lidar without a raster). A pure function of the scene and the pose, so a caller that
    /// sweeps again from the same pose may keep it and pass it to [`Lidar::returns`].
    pub fn cast(&self, scene: &Scene, pose: &Pose) -> Vec<RayHit> {
        let Some(raster) = &self.raster else {
            return Vec::new();
        };
        let origin = RayOrigin {
            position: pose.position(),
            yaw_rad: pose.yaw_rad,
        };
        cast(scene, raster, &origin)
    }

    /// The sweep from the hits [`Lidar::cast`] gave at `pose`: dropout and range noise drawn from
    /// `sweep_index`'s stream, then each return in the map frame.
    pub fn returns(&self, hits: &[RayHit], pose: &Pose, sweep_index: u64) -> RegisteredScan {
        let Some(raster) = &self.raster else {
            return RegisteredScan::default();
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(sweep_index);
        let sigma = self.params.range_noise_sigma_m;
        let noise = Normal::new(0.0, sigma).ok().filter(|_| sigma > 0.0);
        let dropout = self.params.dropout_probability.clamp(0.0, 1.0);
        let columns = raster.columns();
        let mut points = Vec::with_capacity(hits.len());
        for (i, hit) in hits.iter().enumerate() {
            if hit.surface == Surface::Nothing || hit.range_m > self.params.max_range_m {
                continue;
            }
            // Draw both numbers for every return so one return's fate does not shift the next's.
            let dropped = rng.random::<f64>() < dropout;
            let offset_m = noise.map_or(0.0, |n| n.sample(&mut rng));
            if dropped {
                continue;
            }
            let (row, col) = (i / columns, i % columns);
            let range_m = (hit.range_m + offset_m).max(0.0);
            let p = pose.to_map(raster.direction(col, row) * range_m);
            points.push(PointXyzi {
                x: p.x as f32,
                y: p.y as f32,
                z: p.z as f32,
                intensity: row as f32,
            });
        }
        RegisteredScan { points }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::sim::render::demo::{empty, furnished};
    use crate::sim::scene::{Structure, StructureKind};

    /// A wall whose face is the plane x = 3, wide and tall enough that every forward ray within
    /// 100 m meets it.
    fn wall_scene() -> Scene {
        let mut s = empty("wall");
        s.structures.push(Structure {
            kind: StructureKind::Wall,
            centre: [3.05, 0.0, 30.0],
            size: [0.1, 400.0, 60.0],
            heading_rad: 0.0,
            synthesised: false,
        });
        s
    }

    /// Analytic range along unit map direction `d` from `origin`: the wall face x = 3 or the floor.
    fn analytic_range(origin: Vec3, d: Vec3) -> f64 {
        let wall = Some((3.0 - origin.x) / d.x)
            .filter(|t| {
                d.x > 0.0 && (origin.y + t * d.y).abs() <= 200.0 && origin.z + t * d.z <= 60.0
            })
            .unwrap_or(f64::INFINITY);
        let floor = if d.z < 0.0 {
            origin.z / -d.z
        } else {
            f64::INFINITY
        };
        wall.min(floor)
    }

    #[test]
    fn noiseless_ranges_equal_the_analytic_distance_to_a_wall() {
        let scene = wall_scene();
        let lidar = Lidar::new(LidarParams::default().noiseless(), 1);
        let pose = Pose::new(0.2, -0.4, SENSOR_HEIGHT_M, 0.35);
        let raster = lidar.raster.as_ref().expect("valid raster");
        let origin = RayOrigin {
            position: pose.position(),
            yaw_rad: pose.yaw_rad,
        };
        let hits = cast(&scene, raster, &origin);
        let mut expected_points = Vec::new();
        for (i, hit) in hits.iter().enumerate() {
            let (ring, col) = (i / raster.columns(), i % raster.columns());
            let d = raster.direction(col, ring).rotated_z(pose.yaw_rad);
            let expect = analytic_range(pose.position(), d);
            if expect.is_finite() {
                assert!(
                    (hit.range_m - expect).abs() < 1e-6,
                    "ring {ring} col {col}: {hit:?} vs {expect} d {d:?}"
                );
            } else {
                assert_eq!(hit.surface, Surface::Nothing);
            }
            if expect <= lidar.params.max_range_m {
                expected_points.push((ring, pose.position() + d * expect));
            }
        }
        let scan = lidar.sweep(&scene, &pose, 0);
        assert_eq!(scan.points.len(), expected_points.len());
        let on_wall = scan
            .points
            .iter()
            .filter(|p| (p.x - 3.0).abs() < 1e-4)
            .count();
        assert!(on_wall > 5000, "{on_wall} wall returns");
        for (p, (ring, q)) in scan.points.iter().zip(&expected_points) {
            assert_eq!(p.intensity, *ring as f32);
            // Map coordinates are f32: ~1e-7 relative.
            let e = (Vec3::new(p.x as f64, p.y as f64, p.z as f64) - *q).norm();
            assert!(e < 2e-5 * (1.0 + q.norm()), "{p:?} vs {q:?}");
        }
        // Rings are symmetric about the horizon: the middle two are +-1 degree.
        let elevations = lidar.params.ring_elevations_rad();
        assert!((elevations[7] + 1f64.to_radians()).abs() < 1e-12);
        assert!((elevations[15] - 15f64.to_radians()).abs() < 1e-12);
    }

    #[test]
    fn noisy_ranges_stay_within_a_few_sigma_and_drop_about_two_percent() {
        let scene = wall_scene();
        let params = LidarParams::default();
        let lidar = Lidar::new(params.clone(), 42);
        let pose = Pose::new(0.5, -0.2, SENSOR_HEIGHT_M, 0.3);
        let clean = Lidar::new(params.clone().noiseless(), 42).sweep(&scene, &pose, 3);
        let scan = lidar.sweep(&scene, &pose, 3);
        // Noise moves a return along its ray, so the direction to the point is the ray's.
        let errors: Vec<f64> = scan
            .points
            .iter()
            .map(|p| {
                let v = Vec3::new(p.x as f64, p.y as f64, p.z as f64) - pose.position();
                v.norm() - analytic_range(pose.position(), v.normalized())
            })
            .collect();
        assert!(errors.len() > 20_000);
        let sigma = params.range_noise_sigma_m;
        let max = errors.iter().fold(0.0f64, |m, e| m.max(e.abs()));
        assert!(max < 6.0 * sigma, "max error {max}");
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let sd =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        assert!(
            mean.abs() < 0.001 && (sd - sigma).abs() < 0.002,
            "mean {mean} sd {sd}"
        );
        let kept = scan.points.len() as f64 / clean.points.len() as f64;
        assert!((kept - 0.98).abs() < 0.004, "kept {kept}");
    }

    #[test]
    fn a_sweep_is_reproducible_and_sweeps_differ() {
        let scene = furnished(120, 2);
        let lidar = Lidar::new(LidarParams::default(), 9);
        let pose = Pose::new(0.3, 0.1, SENSOR_HEIGHT_M, 1.0);
        let a = lidar.sweep(&scene, &pose, 17);
        let b = Lidar::new(LidarParams::default(), 9).sweep(&scene, &pose, 17);
        assert_eq!(a, b);
        let c = lidar.sweep(&scene, &pose, 18);
        assert_ne!(a, c);
        // About 2% of the 28.8k rays dropped, every ray returns inside the closed room.
        assert!(a.points.len() > 25_000 && a.points.len() < 28_800);
    }

    #[test]
    fn nothing_beyond_max_range() {
        let scene = wall_scene();
        let params = LidarParams {
            max_range_m: 3.2,
            ..LidarParams::default().noiseless()
        };
        let pose = Pose::new(0.0, 0.0, SENSOR_HEIGHT_M, 0.0);
        let scan = Lidar::new(params, 0).sweep(&scene, &pose, 0);
        assert!(!scan.points.is_empty());
        for p in &scan.points {
            let d = Vec3::new(p.x as f64, p.y as f64, p.z as f64) - pose.position();
            assert!(d.norm() <= 3.2 + 1e-5);
        }
    }

    #[test]
    fn bad_parameters_give_empty_sweeps_not_panics() {
        let params = LidarParams {
            rings: 2,
            elevation_min_deg: 5.0,
            elevation_max_deg: 5.0,
            ..LidarParams::default()
        };
        assert!(Lidar::try_new(params.clone(), 0).is_err());
        let scan = Lidar::new(params, 0).sweep(&wall_scene(), &Pose::default(), 0);
        assert!(scan.points.is_empty());
    }
}
