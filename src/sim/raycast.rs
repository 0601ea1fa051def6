//! Ray casting against the scene's boxes, shared by the camera ([`super::render`]) and the lidar
//! ([`super::lidar`]).
//!
//! An [`AngularRaster`] is a grid of rays from one origin: columns are azimuths (a uniform grid that
//! covers the full circle, either direction), rows are elevations (any monotone list within
//! +-89 degrees). Directions are in the sensor frame (x forward, y left, z up) and their cosine and
//! sine tables are computed once per raster, so a raster is built once per resolution and reused.
//!
//! [`cast`] / [`cast_map`] intersect every ray with the scene:
//! - each box (object or structure) is moved into the sensor frame and given conservative angular
//!   bounds: an azimuth interval from its footprint corners, measured from the direction to its
//!   centre (the full circle when the origin stands inside the footprint), and an elevation interval
//!   from the footprint's nearest and farthest horizontal distance and the box's z bounds;
//! - only the rays inside those bounds are slab-tested. The test is split the way the raster is:
//!   the horizontal slab of a column does not depend on the row (it is stored once per box and
//!   column as an interval of horizontal distance), and the vertical slab of a row does not depend
//!   on the column, so a ray costs two multiplications and a few comparisons per box;
//! - the nearest hit per ray wins (a depth buffer), including the implicit floor plane z = 0 under
//!   everything (scenes may also hold a Floor structure box; whichever is nearer wins).
//!
//! A ray that starts inside a box reports the box's exit distance (as [`OrientedBox::ray_hit`]
//! does): a sensor driven into an object sees the object's inside faces, because the platform has no
//! collision physics (cmu-platform.md 2.4).
//!
//! Rows are split over threads with `rayon`; the result does not depend on the split.

use rayon::prelude::*;

use crate::geometry::{OrientedBox, Vec3, wrap_angle};

use super::scene::Scene;

/// Rays steeper than this are not supported (the horizontal slab divides by the cosine of the
/// elevation); the camera spans +-60 degrees and the lidar +-15.
pub const MAX_ABS_ELEVATION_RAD: f64 = 89.0 * std::f64::consts::PI / 180.0;

/// Slack on the angular bounds so that rounding never drops a ray that grazes a box edge.
const ANGLE_SLACK_RAD: f64 = 1e-9;

/// What a ray hit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Surface {
    /// No hit (above the horizon with nothing in the way).
    #[default]
    Nothing,
    /// The implicit floor plane z = 0.
    Floor,
    /// `scene.objects[index]`.
    Object(u32),
    /// `scene.structures[index]`.
    Structure(u32),
}

/// The nearest hit of one ray.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RayHit {
    /// Distance from the origin along the (unit) ray, metres; infinite for [`Surface::Nothing`].
    pub range_m: f64,
    pub surface: Surface,
}

impl RayHit {
    const NOTHING: RayHit = RayHit {
        range_m: f64::INFINITY,
        surface: Surface::Nothing,
    };
}

/// Why a raster could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RasterError {
    #[error("a raster needs at least one column and one row")]
    Empty,
    #[error("azimuth step {step_rad} rad times {columns} columns does not cover the full circle")]
    NotFullCircle { step_rad: f64, columns: usize },
    #[error("elevations must be strictly monotone and within +-89 degrees")]
    BadElevations,
}

/// A grid of ray directions in the sensor frame, with precomputed trigonometry.
#[derive(Debug, Clone, PartialEq)]
pub struct AngularRaster {
    /// Azimuth of column 0 (rad, +left of forward).
    azimuth0_rad: f64,
    /// Azimuth increment per column (rad); negative when azimuth falls with the column index.
    azimuth_step_rad: f64,
    cos_az: Vec<f64>,
    sin_az: Vec<f64>,
    elevation_rad: Vec<f64>,
    cos_el: Vec<f64>,
    sin_el: Vec<f64>,
}

impl AngularRaster {
    /// `columns` azimuths `azimuth0_rad + k * azimuth_step_rad` (which must cover the full circle,
    /// `|step| * columns = 2 pi`) by the rows `elevation_rad` (strictly monotone, within +-89 deg).
    pub fn new(
        azimuth0_rad: f64,
        azimuth_step_rad: f64,
        columns: usize,
        elevation_rad: Vec<f64>,
    ) -> Result<Self, RasterError> {
        if columns == 0 || elevation_rad.is_empty() {
            return Err(RasterError::Empty);
        }
        if ((azimuth_step_rad.abs() * columns as f64) - std::f64::consts::TAU).abs() > 1e-9 {
            return Err(RasterError::NotFullCircle {
                step_rad: azimuth_step_rad,
                columns,
            });
        }
        let in_range = elevation_rad
            .iter()
            .all(|e| e.is_finite() && e.abs() <= MAX_ABS_ELEVATION_RAD);
        let monotone = elevation_rad.windows(2).all(|w| w[1] > w[0])
            || elevation_rad.windows(2).all(|w| w[1] < w[0]);
        if !in_range || !monotone {
            return Err(RasterError::BadElevations);
        }
        let az = |k: usize| azimuth0_rad + k as f64 * azimuth_step_rad;
        Ok(Self {
            azimuth0_rad,
            azimuth_step_rad,
            cos_az: (0..columns).map(|k| az(k).cos()).collect(),
            sin_az: (0..columns).map(|k| az(k).sin()).collect(),
            cos_el: elevation_rad.iter().map(|e| e.cos()).collect(),
            sin_el: elevation_rad.iter().map(|e| e.sin()).collect(),
            elevation_rad,
        })
    }
    pub fn columns(&self) -> usize {
        self.cos_az.len()
    }
    pub fn rows(&self) -> usize {
        self.elevation_rad.len()
    }
    /// Azimuth of column `col` in the sensor frame (rad, not wrapped).
    pub fn azimuth_rad(&self, col: usize) -> f64 {
        self.azimuth0_rad + col as f64 * self.azimuth_step_rad
    }
    pub fn elevation_rad(&self, row: usize) -> f64 {
        self.elevation_rad[row]
    }
    /// Unit direction of ray (col, row) in the sensor frame.
    pub fn direction(&self, col: usize, row: usize) -> Vec3 {
        let ce = self.cos_el[row];
        Vec3::new(
            ce * self.cos_az[col],
            ce * self.sin_az[col],
            self.sin_el[row],
        )
    }

    /// Column segments `(first column, count)` whose azimuths lie in `[lo, hi]` (rad, `lo <= hi`,
    /// `hi - lo < 2 pi`), wrapped onto the circle: at most two.
    fn column_segments(&self, lo: f64, hi: f64) -> Vec<(usize, usize)> {
        let n = self.columns() as i64;
        let (ka, kb) = (
            (lo - self.azimuth0_rad) / self.azimuth_step_rad,
            (hi - self.azimuth0_rad) / self.azimuth_step_rad,
        );
        let (kmin, kmax) = (ka.min(kb).ceil() as i64, ka.max(kb).floor() as i64);
        if kmax < kmin {
            return Vec::new();
        }
        if kmax - kmin + 1 >= n {
            return vec![(0, n as usize)];
        }
        let start = kmin.rem_euclid(n);
        let count = kmax - kmin + 1;
        if start + count <= n {
            vec![(start as usize, count as usize)]
        } else {
            vec![
                (start as usize, (n - start) as usize),
                (0, (start + count - n) as usize),
            ]
        }
    }
}

/// Where the rays start: a point in the map frame and the yaw of the sensor frame the raster is
/// given in (roll and pitch are 0 on the platform).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayOrigin {
    pub position: Vec3,
    pub yaw_rad: f64,
}

/// One box prepared for a cast: in the sensor frame, with its angular bounds and per-column
/// horizontal slab intervals.
struct PreparedBox {
    surface: Surface,
    el_lo_rad: f64,
    el_hi_rad: f64,
    /// Origin z minus box centre z.
    oz_m: f64,
    half_height_m: f64,
    /// Contiguous column runs, each with the offset of its first interval in `intervals`.
    segments: Vec<(usize, usize, usize)>,
    /// Horizontal-distance interval `(s_in, s_out)` of each covered column (empty: `s_in > s_out`).
    intervals: Vec<(f64, f64)>,
}

fn prepare(
    raster: &AngularRaster,
    origin: &RayOrigin,
    b: &OrientedBox,
    surface: Surface,
) -> Option<PreparedBox> {
    if !(b.size.x > 0.0 && b.size.y > 0.0 && b.size.z > 0.0) {
        return None;
    }
    // The box in the sensor frame.
    let local = OrientedBox::new(
        (b.centre - origin.position).rotated_z(-origin.yaw_rad),
        b.size,
        b.yaw_rad - origin.yaw_rad,
    );
    let o = crate::geometry::Vec2::new(0.0, 0.0);
    let inside = local.contains_xy(o);
    let corners = local.corners_xy();
    let d_min = local.distance_xy(o);
    let d_max = corners.iter().map(|c| c.norm()).fold(0.0, f64::max);
    let z_lo = local.z_min();
    let z_hi = local.z_max();
    let el_hi_rad = z_hi.atan2(if z_hi > 0.0 { d_min } else { d_max }) + ANGLE_SLACK_RAD;
    let el_lo_rad = z_lo.atan2(if z_lo < 0.0 { d_min } else { d_max }) - ANGLE_SLACK_RAD;

    let segments = if inside {
        vec![(0, raster.columns())]
    } else {
        let centre_az = local.centre.xy().angle();
        let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
        for c in &corners {
            let d = wrap_angle(c.angle() - centre_az);
            lo = lo.min(d);
            hi = hi.max(d);
        }
        raster.column_segments(
            centre_az + lo - ANGLE_SLACK_RAD,
            centre_az + hi + ANGLE_SLACK_RAD,
        )
    };
    if segments.is_empty() {
        return None;
    }

    // Horizontal slab per column, in the box frame: origin `ob`, direction (cos(az - h), sin(az - h)).
    let ob = (o - local.centre.xy()).rotated(-local.yaw_rad);
    let (sh, ch) = local.yaw_rad.sin_cos();
    let (hx, hy) = (local.size.x / 2.0, local.size.y / 2.0);
    let mut intervals = Vec::new();
    let mut runs = Vec::with_capacity(segments.len());
    for &(start, count) in &segments {
        runs.push((start, count, intervals.len()));
        for col in start..start + count {
            let (ca, sa) = (raster.cos_az[col], raster.sin_az[col]);
            let dx = ca * ch + sa * sh;
            let dy = sa * ch - ca * sh;
            let (ax0, ax1) = slab_1d(ob.x, dx, hx);
            let (ay0, ay1) = slab_1d(ob.y, dy, hy);
            intervals.push((ax0.max(ay0), ax1.min(ay1)));
        }
    }
    Some(PreparedBox {
        surface,
        el_lo_rad,
        el_hi_rad,
        oz_m: -local.centre.z,
        half_height_m: local.size.z / 2.0,
        segments: runs,
        intervals,
    })
}

/// Parameter interval where `o + t d` lies within `[-half, half]` (all of it, or none, when the
/// direction is parallel to the slab).
fn slab_1d(o: f64, d: f64, half: f64) -> (f64, f64) {
    if d.abs() < 1e-12 {
        if o.abs() <= half {
            (f64::NEG_INFINITY, f64::INFINITY)
        } else {
            (f64::INFINITY, f64::NEG_INFINITY)
        }
    } else {
        let inv = 1.0 / d;
        let (a, b) = ((-half - o) * inv, (half - o) * inv);
        if a < b { (a, b) } else { (b, a) }
    }
}

/// Every box of the scene (objects' solid parts, then structures) prepared for a cast from
/// `origin`. A staircase is several boxes (its steps), each hit reported as the one object.
fn prepare_scene(scene: &Scene, raster: &AngularRaster, origin: &RayOrigin) -> Vec<PreparedBox> {
    let objects = scene.objects.iter().enumerate().flat_map(|(i, o)| {
        o.solid_boxes()
            .into_iter()
            .map(move |b| (b, Surface::Object(i as u32)))
    });
    let structures = scene
        .structures
        .iter()
        .enumerate()
        .map(|(i, s)| (s.bbox(), Surface::Structure(i as u32)));
    objects
        .chain(structures)
        .filter_map(|(b, surface)| prepare(raster, origin, &b, surface))
        .collect()
}

/// Cast one row into `hits` (length = columns).
fn cast_row(
    raster: &AngularRaster,
    origin: &RayOrigin,
    boxes: &[PreparedBox],
    row: usize,
    hits: &mut [RayHit],
) {
    let (el, ce, se) = (
        raster.elevation_rad[row],
        raster.cos_el[row],
        raster.sin_el[row],
    );
    // The implicit floor z = 0: every downward ray from above it meets it.
    let floor = if se < 0.0 && origin.position.z > 0.0 {
        RayHit {
            range_m: origin.position.z / -se,
            surface: Surface::Floor,
        }
    } else {
        RayHit::NOTHING
    };
    hits.fill(floor);
    let inv_ce = 1.0 / ce;
    for b in boxes {
        if el < b.el_lo_rad || el > b.el_hi_rad {
            continue;
        }
        let (tz0, tz1) = slab_1d(b.oz_m, se, b.half_height_m);
        if tz0 > tz1 || tz1 < 0.0 {
            continue;
        }
        for &(start, count, offset) in &b.segments {
            let cells = &mut hits[start..start + count];
            let intervals = &b.intervals[offset..offset + count];
            for (hit, &(s0, s1)) in cells.iter_mut().zip(intervals) {
                let t0 = (s0 * inv_ce).max(tz0);
                let t1 = (s1 * inv_ce).min(tz1);
                if t0 > t1 || t1 < 0.0 {
                    continue;
                }
                let t = if t0 >= 0.0 { t0 } else { t1 };
                if t < hit.range_m {
                    *hit = RayHit {
                        range_m: t,
                        surface: b.surface,
                    };
                }
            }
        }
    }
}

/// Cast every ray of `raster` from `origin` and map each nearest hit through `map`; the result is
/// row-major (`row * columns + col`).
pub fn cast_map<T, F>(scene: &Scene, raster: &AngularRaster, origin: &RayOrigin, map: F) -> Vec<T>
where
    T: Send + Copy + Default,
    F: Fn(&RayHit) -> T + Sync,
{
    let boxes = prepare_scene(scene, raster, origin);
    let columns = raster.columns();
    let mut out = vec![T::default(); columns * raster.rows()];
    out.par_chunks_mut(columns).enumerate().for_each_init(
        || vec![RayHit::NOTHING; columns],
        |hits, (row, out_row)| {
            cast_row(raster, origin, &boxes, row, hits);
            for (o, h) in out_row.iter_mut().zip(hits.iter()) {
                *o = map(h);
            }
        },
    );
    out
}

/// Cast every ray of `raster` from `origin`: the nearest hit per ray, row-major.
pub fn cast(scene: &Scene, raster: &AngularRaster, origin: &RayOrigin) -> Vec<RayHit> {
    cast_map(scene, raster, origin, |h| *h)
}

#[cfg(test)]
mod tests {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::sim::scene::{Rgb, SceneObject, Structure, StructureKind};

    fn object(id: u32, centre: [f64; 3], size: [f64; 3], heading_rad: f64) -> SceneObject {
        SceneObject {
            id,
            label: format!("thing {id}"),
            centre,
            size,
            heading_rad,
            colour: Rgb(200, 30, 30),
            colour_name: None,
            attributes: Default::default(),
        }
    }

    fn scene(objects: Vec<SceneObject>, structures: Vec<Structure>) -> Scene {
        Scene {
            name: "t".into(),
            description: None,
            spawn: Default::default(),
            objects,
            structures,
            traversable: None,
        }
    }

    fn raster(columns: usize, rows: usize, el_span_deg: f64) -> AngularRaster {
        let step = std::f64::consts::TAU / columns as f64;
        let els = (0..rows)
            .map(|r| {
                (-el_span_deg + 2.0 * el_span_deg * (r as f64 + 0.5) / rows as f64).to_radians()
            })
            .collect();
        AngularRaster::new(0.3, -step, columns, els).expect("valid raster")
    }

    /// The reference: every box tested with `OrientedBox::ray_hit`, plus the floor plane.
    fn brute_force(scene: &Scene, raster: &AngularRaster, origin: &RayOrigin) -> Vec<RayHit> {
        let mut out = Vec::new();
        for row in 0..raster.rows() {
            for col in 0..raster.columns() {
                let d = raster.direction(col, row).rotated_z(origin.yaw_rad);
                let mut best = RayHit::NOTHING;
                if d.z < 0.0 {
                    best = RayHit {
                        range_m: origin.position.z / -d.z,
                        surface: Surface::Floor,
                    };
                }
                let boxes = scene
                    .objects
                    .iter()
                    .enumerate()
                    .flat_map(|(i, o)| {
                        o.solid_boxes()
                            .into_iter()
                            .map(move |b| (b, Surface::Object(i as u32)))
                    })
                    .chain(
                        scene
                            .structures
                            .iter()
                            .enumerate()
                            .map(|(i, s)| (s.bbox(), Surface::Structure(i as u32))),
                    );
                for (b, s) in boxes {
                    if let Some(t) = b.ray_hit(origin.position, d)
                        && t < best.range_m
                    {
                        best = RayHit {
                            range_m: t,
                            surface: s,
                        };
                    }
                }
                out.push(best);
            }
        }
        out
    }

    #[test]
    fn agrees_with_the_reference_slab_test_on_random_scenes() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for trial in 0..6 {
            let objects = (0..25)
                .map(|i| {
                    object(
                        i,
                        [
                            rng.random_range(-4.0..4.0),
                            rng.random_range(-4.0..4.0),
                            rng.random_range(0.1..2.0),
                        ],
                        [
                            rng.random_range(0.05..2.0),
                            rng.random_range(0.05..2.0),
                            rng.random_range(0.05..1.5),
                        ],
                        rng.random_range(-3.2..3.2),
                    )
                })
                .collect();
            let walls = vec![Structure {
                kind: StructureKind::Wall,
                centre: [0.0, 5.0, 1.25],
                size: [10.0, 0.1, 2.5],
                heading_rad: 0.0,
                synthesised: false,
            }];
            let s = scene(objects, walls);
            let r = raster(360, 90, 60.0);
            let origin = RayOrigin {
                position: Vec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    0.985,
                ),
                yaw_rad: rng.random_range(-3.0..3.0),
            };
            let fast = cast(&s, &r, &origin);
            let slow = brute_force(&s, &r, &origin);
            for (i, (a, b)) in fast.iter().zip(&slow).enumerate() {
                assert_eq!(
                    a.surface, b.surface,
                    "trial {trial} ray {i}: {a:?} vs {b:?}"
                );
                if a.range_m.is_finite() {
                    assert!(
                        (a.range_m - b.range_m).abs() < 1e-9,
                        "trial {trial} ray {i}"
                    );
                }
            }
        }
    }

    #[test]
    fn floor_below_the_horizon_is_at_h_over_sin_of_depression() {
        let s = scene(Vec::new(), Vec::new());
        let r = raster(8, 40, 60.0);
        let h = 0.985;
        let origin = RayOrigin {
            position: Vec3::new(1.0, 2.0, h),
            yaw_rad: 0.4,
        };
        let hits = cast(&s, &r, &origin);
        for row in 0..r.rows() {
            let e = r.elevation_rad(row);
            for col in 0..r.columns() {
                let hit = hits[row * r.columns() + col];
                if e < 0.0 {
                    assert_eq!(hit.surface, Surface::Floor);
                    assert!((hit.range_m - h / (-e).sin()).abs() < 1e-12);
                } else {
                    assert_eq!(hit.surface, Surface::Nothing);
                }
            }
        }
    }

    #[test]
    fn a_box_around_the_origin_is_seen_all_round() {
        // Origin inside the footprint of a ceiling slab: every upward ray meets it.
        let ceiling = Structure {
            kind: StructureKind::Ceiling,
            centre: [0.0, 0.0, 2.55],
            size: [6.0, 6.0, 0.1],
            heading_rad: 0.2,
            synthesised: false,
        };
        let s = scene(Vec::new(), vec![ceiling]);
        let r = raster(72, 20, 60.0);
        let origin = RayOrigin {
            position: Vec3::new(0.5, -0.5, 1.0),
            yaw_rad: 0.0,
        };
        let hits = cast(&s, &r, &origin);
        for row in 0..r.rows() {
            for col in 0..r.columns() {
                let hit = hits[row * r.columns() + col];
                if r.elevation_rad(row) > 30f64.to_radians() {
                    assert_eq!(hit.surface, Surface::Structure(0), "row {row} col {col}");
                }
            }
        }
    }

    /// A staircase (form `stairs`) is hit as its steps: a horizontal ray at sensor height under
    /// the high end passes through the box to the wall behind it, one at the low end hits the
    /// steps, and every hit is still reported as the one object.
    #[test]
    fn a_flight_is_hit_as_its_steps_and_free_under_its_high_end() {
        use crate::sim::scene::{FORM_KEY, FORM_STAIRS, RISES_TOWARD_KEY};
        // Flight along +x from x = 1 to 4.6, 2.9 m high, rising toward +x; a wall at x = 8.
        let mut stairs = object(1, [2.8, 0.0, 1.45], [3.6, 1.1, 2.9], 0.0);
        stairs
            .attributes
            .insert(FORM_KEY.into(), FORM_STAIRS.into());
        stairs
            .attributes
            .insert(RISES_TOWARD_KEY.into(), "+length".into());
        let wall = Structure {
            kind: StructureKind::Wall,
            centre: [8.0, 0.0, 1.4],
            size: [0.1, 20.0, 2.8],
            heading_rad: 0.0,
            synthesised: false,
        };
        let s = scene(vec![stairs], vec![wall]);
        // One horizontal row, looking along +y through the flight's width (x fixed per origin).
        let r = AngularRaster::new(0.0, std::f64::consts::TAU / 360.0, 360, vec![0.0])
            .expect("valid raster");
        let look = |x: f64| {
            let origin = RayOrigin {
                position: Vec3::new(x, -3.0, 0.75),
                yaw_rad: std::f64::consts::FRAC_PI_2,
            };
            cast(&s, &r, &origin)[0]
        };
        // Low end: the step holding 0.75 m height (the fifth, 0.725-0.906 m) covers x 1.9-2.125.
        let low = look(2.0);
        assert_eq!(low.surface, Surface::Object(0));
        assert!((low.range_m - 2.45).abs() < 1e-6, "{low:?}");
        // High end: every step there is above 1.25 m; the ray goes through to nothing.
        let high = look(4.0);
        assert_ne!(high.surface, Surface::Object(0), "{high:?}");
        // Looking up +x from under the high end at 0.75 m: the wall, not the box's face.
        let origin = RayOrigin {
            position: Vec3::new(4.0, 0.0, 0.75),
            yaw_rad: 0.0,
        };
        let ahead = cast(&s, &r, &origin)[0];
        assert_eq!(ahead.surface, Surface::Structure(0), "{ahead:?}");
        // The agreement with the brute force holds for the parts too.
        assert_eq!(cast(&s, &r, &origin), brute_force(&s, &r, &origin));
    }

    #[test]
    fn rasters_must_cover_the_circle_with_monotone_rows() {
        assert!(AngularRaster::new(0.0, 0.1, 10, vec![0.0]).is_err());
        assert!(
            AngularRaster::new(0.0, std::f64::consts::TAU / 10.0, 10, vec![0.1, 0.0, 0.2]).is_err()
        );
        assert!(AngularRaster::new(0.0, std::f64::consts::TAU / 10.0, 10, vec![1.6]).is_err());
        assert!(AngularRaster::new(0.0, std::f64::consts::TAU / 10.0, 10, vec![-0.1, 0.2]).is_ok());
    }
}
