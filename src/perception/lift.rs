//! Ground -> lift -> gate: a 2D box on a gnomonic face becomes a bearing in the map frame; the
//! **median** range of scan returns in a narrow cone about that bearing becomes its depth; three
//! gates refuse a lift that two measurements no model sees contradict (paper, Methodology
//! "Perception"); a measured candidate's box is fitted to the scan points inside the 2D box's frustum
//! near the cone median, never a cube sized from a prior.
//!
//! The gates, each a named reason:
//! - *elevation floor*: the bearing points below the scanner's lowest ray (-15 degrees on a VLP-16),
//!   where a cone would only sample floor (not applied to a flat class, a rug or a mat, whose
//!   returns are the floor's: see `SizeRange::height_max_m`);
//! - *empty cone*: too few returns in the cone to trust a median;
//! - *implied size*: the box's angular extent at the measured range implies a size the noun cannot
//!   have (a "cup" 2 m wide, a "sofa" 5 cm long).
//!
//! A gated lift keeps its bearing, so the caller can still make an unmeasured handle of it.

use crate::geometry::camera::{CAMERA_OFFSET_Z_M, Gnomonic};
use crate::geometry::{Bearing, OrientedBox, Pose, Vec3, ViewExtent, complete_box, fit_box};
use crate::world::scan_map::{ConeQuery, ScanMap};

use super::size_prior::SizePriors;

/// Thresholds of the lift; the configuration's `[lift]` section (angles in degrees there, `_deg`).
/// The paper names the gates but not their numbers; these defaults are ours unless a field cites
/// the platform.
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(default, deny_unknown_fields)]
pub struct LiftParams {
    /// Half-angle of the range cone about the box-centre bearing (rad; `cone_half_angle_deg` in the
    /// file). 1.5 degrees: narrow enough to stay on a chair at 8 m (0.2 m radius), wide enough to
    /// span the VLP-16's 2 degree ring spacing together with returns accumulated from other poses.
    #[serde(rename = "cone_half_angle_deg", with = "super::degrees")]
    #[schemars(with = "f64")]
    pub cone_half_angle_rad: f64,
    /// Fewest cone returns for a median (the empty-cone gate). 5: ours.
    pub min_cone_returns: usize,
    /// Lowest bearing elevation accepted (rad; `elevation_floor_deg` in the file): the VLP-16's
    /// lowest ring, -15 degrees (platform fact). Not applied to a flat class (a size prior with
    /// `height_max_m`): it lies on the floor, which the accumulated map holds from farther poses.
    #[serde(rename = "elevation_floor_deg", with = "super::degrees")]
    #[schemars(with = "f64")]
    pub elevation_floor_rad: f64,
    /// The implied-size gate accepts a largest dimension in [min / slack, max * slack] of the noun's
    /// size prior. 2.0: ours.
    pub size_slack: f64,
    /// Farthest return considered (m). 30: ours (the VLP-16 itself reaches 100 m).
    pub max_range_m: f64,
    /// Points within this distance of the cone median (along the range) belong to the object when
    /// fitting its box (m), and within the largest dimension of its class's size prior when that is
    /// less. 0.6: ours.
    pub depth_window_m: f64,
    /// Points less than this above the floor are floor: never a range sample nor part of a box (m),
    /// except for a flat class, whose returns are those within this of the floor and of the
    /// class's height above it. 0.05: ours, above the VLP-16's +-3 cm range noise.
    pub floor_clearance_m: f64,
    /// Height of the sensor above the floor (m): the floor lies at `sensor z - this`. 0.75: the
    /// challenge's `vehicleHeight` (platform fact).
    pub sensor_height_m: f64,
    /// Height of the camera above the lidar (m). 0.235: the challenge's `cameraOffsetZ` (platform
    /// fact; `geometry::camera::CAMERA_OFFSET_Z_M`).
    pub camera_offset_z_m: f64,
    /// A gap along the range larger than this splits the cone's returns into surfaces (m). 0.3:
    /// ours.
    pub surface_gap_m: f64,
    /// Fewest frustum points for a fitted box. 4: the fewest that span a box.
    pub min_fit_points: usize,
    /// A fitted box thinner than this along the line of sight is a face seen head-on: it is given
    /// depth (`geometry::complete_box`) until another view measures it (m). 0.15: ours.
    pub min_depth_m: f64,
    /// The most depth such a completion adds (m). 1.0: ours.
    pub max_completed_depth_m: f64,
    /// Where `ground`'s range comes from: `lidar` (the median of the returns in the cone: the
    /// paper's lift) or `model` (the VLM's own `distance_m`, the paper's "w/o lift" ablation arm:
    /// a box of the size the image implies at that distance, no gates but the elevation floor).
    /// Default `lidar`. The 2 Hz detector's observations are lifted by the lidar either way.
    pub range_source: RangeSource,
}

/// Where `ground` takes an object's range from (`[lift] range_source`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum RangeSource {
    /// The median of the lidar returns in a cone about the box centre's bearing.
    #[default]
    Lidar,
    /// The VLM's own estimate (`distance_m` in its answer).
    Model,
}

impl Default for LiftParams {
    fn default() -> Self {
        Self {
            cone_half_angle_rad: 1.5f64.to_radians(),
            min_cone_returns: 5,
            elevation_floor_rad: (-15f64).to_radians(),
            size_slack: 2.0,
            max_range_m: 30.0,
            depth_window_m: 0.6,
            floor_clearance_m: 0.05,
            sensor_height_m: 0.75,
            camera_offset_z_m: CAMERA_OFFSET_Z_M,
            surface_gap_m: 0.3,
            min_fit_points: 4,
            min_depth_m: 0.15,
            max_completed_depth_m: 1.0,
            range_source: RangeSource::Lidar,
        }
    }
}

/// One candidate to lift: a VLM box on a face, with the sensor pose at the image's stamp.
#[derive(Debug, Clone, Copy)]
pub struct LiftInput<'a> {
    pub face: &'a Gnomonic,
    /// `[x_min, y_min, x_max, y_max]` in face pixels.
    pub bbox_px: [f64; 4],
    /// Pose of the sensor (lidar) when the panorama was taken.
    pub sensor_pose: Pose,
    /// Camera height above the sensor (0.235 m on the challenge robot).
    pub camera_offset_z_m: f64,
    /// The noun, for the size prior.
    pub label: &'a str,
}

/// Why a lift was refused.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Gate {
    ElevationFloor {
        elevation_rad: f64,
        floor_rad: f64,
    },
    EmptyCone {
        returns: usize,
        needed: usize,
    },
    ImpliedSize {
        implied_m: f64,
        min_m: f64,
        max_m: f64,
    },
    /// `range_source = "model"` and the VLM gave no `distance_m` for the box.
    NoModelRange,
}

impl Gate {
    /// Stable reason code.
    pub fn code(&self) -> &'static str {
        match self {
            Gate::ElevationFloor { .. } => "elevation_floor",
            Gate::EmptyCone { .. } => "empty_cone",
            Gate::ImpliedSize { .. } => "implied_size",
            Gate::NoModelRange => "no_model_range",
        }
    }
}

/// A measured candidate.
#[derive(Debug, Clone, PartialEq)]
pub struct Measured {
    /// Cone-median range from the camera (m).
    pub range_m: f64,
    /// The bearing at the median range.
    pub point: Vec3,
    /// Returns on the nearest surface in the cone (the median's sample; for a flat class, the
    /// returns at its heights in the whole box).
    pub cone_returns: usize,
    /// Box fitted to the frustum points near the median; `None` when too few points support one.
    pub bbox: Option<OrientedBox>,
    /// The points the box was fitted to.
    pub support: Vec<Vec3>,
    /// What the image saw of its height at the measured range, and from where.
    pub view: ViewExtent,
}

/// The outcome of a lift.
#[derive(Debug, Clone, PartialEq)]
pub enum LiftOutcome {
    Measured(Measured),
    Gated(Gate),
}

/// A lift: always a bearing, and either a measurement or the gate that refused it.
#[derive(Debug, Clone, PartialEq)]
pub struct Lift {
    pub bearing: Bearing,
    pub outcome: LiftOutcome,
}

fn to_map(pose: &Pose, d_cam: Vec3) -> Vec3 {
    d_cam.rotated_z(pose.yaw_rad).normalized()
}

fn angle_between(a: Vec3, b: Vec3) -> f64 {
    (a.normalized().dot(b.normalized())).clamp(-1.0, 1.0).acos()
}

/// Lift one candidate against the accumulated scan.
pub fn lift(map: &ScanMap, priors: &SizePriors, params: &LiftParams, input: &LiftInput) -> Lift {
    let [x0, y0, x1, y1] = input.bbox_px;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let face = input.face;
    let pose = &input.sensor_pose;
    let bearing = bearing_of(input);
    let origin = bearing.origin;
    let gated = |g: Gate| Lift {
        bearing,
        outcome: LiftOutcome::Gated(g),
    };

    let prior = priors.range_for(input.label);
    // A flat class (a rug, a bath mat) lies on the floor: its returns are the floor's, up to the
    // class's height, and a bearing below the scanner's lowest ray is where it is, not a reason to
    // refuse (the accumulated map holds that floor from farther poses). Every other class keeps
    // only what stands clear of the floor, as the detector's mask lift does
    // (`perception::builder::mask_lift`).
    let floor = pose.z - params.sensor_height_m;
    let flat = prior.height_max_m.is_some();
    let heights = prior.return_heights(floor, params.floor_clearance_m);
    let off_floor = |p: &Vec3| heights.contains(&p.z);
    if !flat && bearing.elevation_rad < params.elevation_floor_rad {
        return gated(Gate::ElevationFloor {
            elevation_rad: bearing.elevation_rad,
            floor_rad: params.elevation_floor_rad,
        });
    }
    let mut ranges: Vec<f64> = if flat {
        // A flat object covers its image box's floor, where the lowest rings leave streaks a narrow
        // cone misses: its range samples are every return in the box at the class's heights.
        frustum_points(map, face, pose, origin, input.bbox_px, params.max_range_m)
            .into_iter()
            .filter(|f| off_floor(&f.point))
            .map(|f| f.range_m)
            .collect()
    } else {
        // An accumulated map holds what lies behind the object too (seen from other poses), and
        // the cone runs on into the floor: keep the class's heights (above), split them into
        // surfaces along the range, and take the median of the nearest surface with enough
        // returns.
        let cone = map.cone_returns(&ConeQuery {
            origin,
            azimuth_rad: bearing.azimuth_rad,
            elevation_rad: bearing.elevation_rad,
            half_angle_rad: params.cone_half_angle_rad,
            max_range_m: params.max_range_m,
        });
        cone.points
            .iter()
            .zip(&cone.ranges_m)
            .filter(|(p, _)| off_floor(p))
            .map(|(_, r)| *r)
            .collect()
    };
    ranges.sort_by(f64::total_cmp);
    let returns = ranges.len();
    // The floor under a flat object is one surface however the rings streak it.
    let gap_m = if flat {
        f64::INFINITY
    } else {
        params.surface_gap_m
    };
    let Some(surface) = nearest_surface(&ranges, gap_m, params.min_cone_returns) else {
        return gated(Gate::EmptyCone {
            returns,
            needed: params.min_cone_returns,
        });
    };
    let range_m = surface[(surface.len() - 1) / 2];

    // Implied size: angular extents across the box centre, at the measured range. A box cut by the
    // face border may be truncated, so it is only judged too small when it lies wholly inside.
    let dir = |x: f64, y: f64| face.direction_of(x, y);
    let ang_w = angle_between(dir(x0, cy), dir(x1, cy));
    let ang_h = angle_between(dir(cx, y0), dir(cx, y1));
    let implied_m = 2.0 * range_m * (ang_w.max(ang_h) / 2.0).tan();
    let n = face.size as f64;
    let touches_border = x0 <= 1.0 || y0 <= 1.0 || x1 >= n - 1.0 || y1 >= n - 1.0;
    let too_big = implied_m > prior.max_m * params.size_slack;
    let too_small = !touches_border && implied_m < prior.min_m / params.size_slack;
    if too_big || too_small {
        return gated(Gate::ImpliedSize {
            implied_m,
            min_m: prior.min_m,
            max_m: prior.max_m,
        });
    }

    // Box fit: scan points whose direction projects inside the 2D box, near the median range: no
    // farther from it than the class can span (a cup's returns cannot lie 0.6 m apart along the
    // range, so the table top or the shelf behind it is not the cup).
    // A flat object spans up to its class's size along the floor, whatever the depth window.
    let window_m = if flat {
        prior.max_m
    } else {
        params.depth_window_m.min(prior.max_m)
    };
    let support: Vec<Vec3> = frustum_points(
        map,
        face,
        pose,
        origin,
        input.bbox_px,
        (range_m + window_m).min(params.max_range_m),
    )
    .into_iter()
    .filter(|f| (f.range_m - range_m).abs() <= window_m && off_floor(&f.point))
    .map(|f| f.point)
    .collect();
    let mut view = view_extent(face, origin, input.bbox_px, range_m, bearing.elevation_rad);
    prior.bound_flat_view(&mut view, floor);
    let bbox = (support.len() >= params.min_fit_points).then(|| {
        complete_box(
            &fit_box(&support),
            &view,
            params.min_depth_m,
            params.max_completed_depth_m,
            floor,
        )
    });
    Lift {
        bearing,
        outcome: LiftOutcome::Measured(Measured {
            range_m,
            point: origin + bearing.direction() * range_m,
            cone_returns: surface.len(),
            bbox,
            support,
            view,
        }),
    }
}

/// The bearing of the box centre: from the camera (the sensor raised by the mount), in `map`.
fn bearing_of(input: &LiftInput) -> Bearing {
    let [x0, y0, x1, y1] = input.bbox_px;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let pose = &input.sensor_pose;
    let origin = pose.position() + Vec3::new(0.0, 0.0, input.camera_offset_z_m);
    let axis = to_map(pose, input.face.direction_of(cx, cy));
    Bearing {
        origin,
        azimuth_rad: axis.y.atan2(axis.x),
        elevation_rad: axis.z.clamp(-1.0, 1.0).asin(),
    }
}

/// The "w/o lift" arm's lift (`[lift] range_source = "model"`): the box at the VLM's own
/// `distance_m` along the box centre's bearing, as wide and as tall as the image's box spans at that
/// distance (as deep as it is wide), yawed to face the camera. Nothing from the lidar: the only gate
/// is the elevation floor, so what the model says reaches the graph as a measurement.
pub fn lift_at_model_range(params: &LiftParams, input: &LiftInput, distance_m: f64) -> Lift {
    let [x0, y0, x1, y1] = input.bbox_px;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let face = input.face;
    let bearing = bearing_of(input);
    let origin = bearing.origin;
    if bearing.elevation_rad < params.elevation_floor_rad {
        return Lift {
            bearing,
            outcome: LiftOutcome::Gated(Gate::ElevationFloor {
                elevation_rad: bearing.elevation_rad,
                floor_rad: params.elevation_floor_rad,
            }),
        };
    }
    let range_m = distance_m.max(params.min_depth_m);
    let dir = |x: f64, y: f64| face.direction_of(x, y);
    let width = 2.0 * range_m * (angle_between(dir(x0, cy), dir(x1, cy)) / 2.0).tan();
    let height = 2.0 * range_m * (angle_between(dir(cx, y0), dir(cx, y1)) / 2.0).tan();
    let point = origin + bearing.direction() * range_m;
    let size = Vec3::new(
        width.max(params.min_depth_m),
        width.max(params.min_depth_m),
        height.max(params.min_depth_m),
    );
    let bbox = OrientedBox::new(point, size, bearing.azimuth_rad);
    // The box's corners stand in for the lidar support the graph fits and fuses.
    let support: Vec<Vec3> = bbox
        .corners_xy()
        .iter()
        .flat_map(|c| {
            [
                Vec3::new(c.x, c.y, point.z - size.z / 2.0),
                Vec3::new(c.x, c.y, point.z + size.z / 2.0),
            ]
        })
        .collect();
    let view = view_extent(face, origin, input.bbox_px, range_m, bearing.elevation_rad);
    Lift {
        bearing,
        outcome: LiftOutcome::Measured(Measured {
            range_m,
            point,
            cone_returns: 0,
            bbox: Some(bbox),
            support,
            view,
        }),
    }
}

/// A scan point seen through a face: where it is, its range from the camera, and its pixel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrustumPoint {
    pub point: Vec3,
    pub range_m: f64,
    pub px: (f64, f64),
}

/// The accumulated scan's points within `max_range_m` of the camera at `origin` (the sensor `pose`
/// raised to the camera) that project inside `bbox_px` of `face`. Shared by `ground`'s lift (box
/// fit) and the perception loop's mask lift.
pub fn frustum_points(
    map: &ScanMap,
    face: &Gnomonic,
    pose: &Pose,
    origin: Vec3,
    bbox_px: [f64; 4],
    max_range_m: f64,
) -> Vec<FrustumPoint> {
    let [x0, y0, x1, y1] = bbox_px;
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let centre = face.direction_of(cx, cy);
    let corners = [
        face.direction_of(x0, y0),
        face.direction_of(x1, y0),
        face.direction_of(x0, y1),
        face.direction_of(x1, y1),
    ];
    let half = corners
        .iter()
        .map(|c| angle_between(*c, centre))
        .fold(0.0, f64::max);
    let axis = to_map(pose, centre);
    let wide = map.cone_returns(&ConeQuery {
        origin,
        azimuth_rad: axis.y.atan2(axis.x),
        elevation_rad: axis.z.clamp(-1.0, 1.0).asin(),
        half_angle_rad: half,
        max_range_m,
    });
    wide.points
        .iter()
        .zip(&wide.ranges_m)
        .filter_map(|(p, r)| {
            let d_cam = (*p - origin).rotated_z(-pose.yaw_rad);
            let (x, y) = face.project(d_cam)?;
            (x >= x0 && x <= x1 && y >= y0 && y <= y1).then_some(FrustumPoint {
                point: *p,
                range_m: *r,
                px: (x, y),
            })
        })
        .collect()
}

/// What the image saw of an object's height: the box's top and bottom edges at the surface's
/// horizontal range (the lidar's rings are 2 degrees apart and miss the bottom at range).
pub fn view_extent(
    face: &Gnomonic,
    origin: Vec3,
    bbox_px: [f64; 4],
    range_m: f64,
    elevation_rad: f64,
) -> ViewExtent {
    let horizontal_m = range_m * elevation_rad.cos();
    view_extent_between(face, origin, bbox_px, horizontal_m, horizontal_m)
}

/// What the image saw of an object's height when the lidar put its visible surfaces between
/// `near_m` and `far_m` of horizontal distance from the camera: each box edge's ray is cut at both
/// distances and the tighter height kept. A descending ray (the top edge of a table seen from
/// above) meets the object's far side, not its front, so cutting it at the front's range alone
/// lifted a 0.42 m coffee table's top to 0.7 m; an ascending ray (a tall bookshelf's top) meets
/// the front.
pub fn view_extent_between(
    face: &Gnomonic,
    origin: Vec3,
    bbox_px: [f64; 4],
    near_m: f64,
    far_m: f64,
) -> ViewExtent {
    let [x0, y0, x1, y1] = bbox_px;
    let cx = (x0 + x1) / 2.0;
    let z_at = |y: f64, horizontal_m: f64| {
        let d = face.direction_of(cx, y).normalized();
        origin.z + horizontal_m * d.z / d.x.hypot(d.y).max(1e-9)
    };
    let (near_m, far_m) = (near_m.min(far_m), far_m.max(near_m));
    ViewExtent {
        viewer: origin.xy(),
        z_min: z_at(y1, near_m).max(z_at(y1, far_m)),
        z_max: z_at(y0, near_m).min(z_at(y0, far_m)),
    }
}

/// The nearest run of sorted ranges with no gap over `gap_m` that has at least `min_len` returns.
fn nearest_surface(sorted: &[f64], gap_m: f64, min_len: usize) -> Option<&[f64]> {
    let mut start = 0;
    for i in 1..=sorted.len() {
        if i == sorted.len() || sorted[i] - sorted[i - 1] > gap_m {
            if i - start >= min_len.max(1) {
                return Some(&sorted[start..i]);
            }
            start = i;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Vec2, iou_3d};
    use crate::world::scan_map::ScanMapParams;

    /// A scan of a box's visible surfaces from the origin, dense as an accumulated map.
    fn sample_box(map: &mut ScanMap, b: &OrientedBox) {
        let step = 0.03;
        let (l, w, h) = (b.size.x, b.size.y, b.size.z);
        let nx = (l / step) as i32;
        let ny = (w / step) as i32;
        let nz = ((h / step) as i32).max(1);
        for i in 0..=nx {
            for j in 0..=ny {
                for k in 0..=nz {
                    let on_surface = i == 0 || i == nx || j == 0 || j == ny || k == nz;
                    if !on_surface {
                        continue;
                    }
                    let local = Vec2::new(
                        -l / 2.0 + i as f64 * l / nx as f64,
                        -w / 2.0 + j as f64 * w / ny as f64,
                    );
                    let p = b.centre.xy() + local.rotated(b.yaw_rad);
                    let z = b.z_min() + k as f64 * h / nz as f64;
                    map.insert([p.x as f32, p.y as f32, z as f32]);
                }
            }
        }
    }

    fn floor(map: &mut ScanMap) {
        for i in -100..100 {
            for j in -100..100 {
                map.insert([i as f32 * 0.1, j as f32 * 0.1, 0.0]);
            }
        }
    }

    fn setup(b: &OrientedBox) -> (ScanMap, Gnomonic, Pose) {
        let mut map = ScanMap::new(ScanMapParams::default());
        floor(&mut map);
        sample_box(&mut map, b);
        (
            map,
            Gnomonic {
                yaw_rad: 0.0,
                fov_rad: 90f64.to_radians(),
                size: 640,
            },
            Pose::new(0.0, 0.0, 0.75, 0.0),
        )
    }

    /// `lift` with the built-in priors and the default parameters, the camera on the challenge's
    /// mount.
    fn lift_as(map: &ScanMap, face: &Gnomonic, pose: Pose, bbox_px: [f64; 4], label: &str) -> Lift {
        let input = LiftInput {
            face,
            bbox_px,
            sensor_pose: pose,
            camera_offset_z_m: 0.235,
            label,
        };
        lift(map, &SizePriors::builtin(), &LiftParams::default(), &input)
    }

    /// The pixel box of an oriented box seen through a face.
    fn project_box(face: &Gnomonic, pose: &Pose, b: &OrientedBox, cam_z: f64) -> [f64; 4] {
        let origin = pose.position() + Vec3::new(0.0, 0.0, cam_z);
        let mut bb = [
            f64::INFINITY,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NEG_INFINITY,
        ];
        for c in b.corners_xy() {
            for z in [b.z_min(), b.z_max()] {
                if let Some((x, y)) = face.project(Vec3::new(c.x, c.y, z) - origin) {
                    bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
                }
            }
        }
        bb
    }

    #[test]
    fn a_chair_is_measured_and_its_box_fitted() {
        let chair = OrientedBox::new(Vec3::new(4.0, 0.5, 0.48), Vec3::new(0.5, 0.5, 0.96), 0.3);
        let (map, face, pose) = setup(&chair);
        let bbox_px = project_box(&face, &pose, &chair, 0.235);
        let l = lift_as(&map, &face, pose, bbox_px, "chair");
        let LiftOutcome::Measured(m) = l.outcome else {
            panic!("gated: {:?}", l.outcome)
        };
        assert!(
            chair.distance_xy(m.point.xy()) < 0.25,
            "lifted point {:?}",
            m.point
        );
        let fitted = m.bbox.expect("a box");
        assert!(
            iou_3d(&fitted, &chair) > 0.5,
            "iou {} fitted {fitted:?}",
            iou_3d(&fitted, &chair)
        );
    }

    #[test]
    fn a_small_object_keeps_its_box_off_what_stands_behind_it() {
        // A cup on a shelf 2.5 m ahead, the shelf's back 0.4 m behind it: the VLM's box (the
        // cup's, grown by a fifth) takes in the back along the same bearings.
        let cup = OrientedBox::new(Vec3::new(2.5, 0.0, 0.81), Vec3::new(0.09, 0.09, 0.12), 0.0);
        let back = OrientedBox::new(Vec3::new(2.92, 0.0, 1.0), Vec3::new(0.03, 1.2, 0.5), 0.0);
        let (mut map, face, pose) = setup(&cup);
        sample_box(&mut map, &back);
        let [x0, y0, x1, y1] = project_box(&face, &pose, &cup, 0.235);
        let (gx, gy) = ((x1 - x0) * 0.1, (y1 - y0) * 0.1);
        let bbox_px = [x0 - gx, y0 - gy, x1 + gx, y1 + gy];
        let fitted = |label: &str| match lift_as(&map, &face, pose, bbox_px, label).outcome {
            LiftOutcome::Measured(m) => m.bbox.expect("a box"),
            other => panic!("gated: {other:?}"),
        };
        let plan = |b: &OrientedBox| b.size.x.max(b.size.y);
        let as_cup = fitted("cup");
        assert!(plan(&as_cup) < 0.3, "cup's box {as_cup:?}");
        assert!(cup.distance_xy(as_cup.centre.xy()) < 0.1, "{as_cup:?}");
        // A class without a prior (the default's 3 m) keeps the whole window, and the back in it.
        let unknown = fitted("gizmo");
        assert!(plan(&unknown) > 0.35, "unknown's box {unknown:?}");
    }

    #[test]
    fn a_flat_object_on_the_floor_is_measured_below_the_lowest_ring() {
        // A bath mat 2.2 m ahead: its centre is 24 degrees below the camera's horizon, under the
        // scanner's lowest ring, and its returns are the floor's. A non-flat class there is refused
        // (elevation floor); the mat is measured from the floor the map holds.
        let mat = OrientedBox::new(Vec3::new(2.2, 0.3, 0.005), Vec3::new(0.8, 0.5, 0.01), 0.2);
        let (map, face, pose) = setup(&mat);
        let bbox_px = project_box(&face, &pose, &mat, 0.235);
        let run = |label: &str| lift_as(&map, &face, pose, bbox_px, label);
        let l = run("bath mat");
        assert!(l.bearing.elevation_rad < LiftParams::default().elevation_floor_rad);
        let LiftOutcome::Measured(m) = l.outcome else {
            panic!("gated: {:?}", l.outcome)
        };
        let b = m.bbox.expect("a box");
        assert!(mat.distance_xy(b.centre.xy()) < 0.15, "{b:?}");
        assert!(b.z_max() < 0.1 && b.size.x < 1.0, "{b:?}");
        assert!(iou_3d(&b, &mat) > 0.1, "iou {} {b:?}", iou_3d(&b, &mat));
        assert!(matches!(
            run("box").outcome,
            LiftOutcome::Gated(Gate::ElevationFloor { .. })
        ));
    }

    #[test]
    fn the_model_range_arm_puts_the_box_where_the_model_says() {
        // A chair 4 m ahead (camera at 0.985 m, the chair's centre at 0.48 m): its near face is
        // ~3.75 m from the camera. Told 3.8 m, the box lands on the chair; told 6.8 m (the model
        // 3 m long), the box lands 3 m further along the same bearing, with no lidar consulted.
        let chair = OrientedBox::new(Vec3::new(4.0, 0.0, 0.48), Vec3::new(0.5, 0.5, 0.96), 0.0);
        let (_, face, pose) = setup(&chair);
        let input = LiftInput {
            face: &face,
            bbox_px: project_box(&face, &pose, &chair, 0.235),
            sensor_pose: pose,
            camera_offset_z_m: 0.235,
            label: "chair",
        };
        let p = LiftParams {
            range_source: RangeSource::Model,
            ..LiftParams::default()
        };
        let at = |d: f64| match lift_at_model_range(&p, &input, d).outcome {
            LiftOutcome::Measured(m) => m,
            other => panic!("gated: {other:?}"),
        };
        let near = at(3.8);
        let b = near.bbox.expect("a box");
        assert!(chair.distance_xy(b.centre.xy()) < 0.3, "{b:?}");
        // The image's box spans the chair's width and height at that range (within a pixel or so).
        assert!(
            (b.size.x - 0.5).abs() < 0.15 && (b.size.z - 0.96).abs() < 0.25,
            "{b:?}"
        );
        assert_eq!(near.support.len(), 8);
        let far = at(6.8);
        let shift = far.point - near.point;
        assert!((shift.norm() - 3.0).abs() < 1e-9, "{shift:?}");
        assert!(
            far.bbox.expect("a box").size.x > b.size.x * 1.6,
            "farther is bigger"
        );
    }

    #[test]
    fn gates_fire_and_stay_quiet() {
        let chair = OrientedBox::new(Vec3::new(4.0, 0.0, 0.48), Vec3::new(0.5, 0.5, 0.96), 0.0);
        let (map, face, pose) = setup(&chair);
        let priors = SizePriors::builtin();
        let p = LiftParams::default();
        let bbox_px = project_box(&face, &pose, &chair, 0.235);
        let run = |bbox_px: [f64; 4], label: &str, map: &ScanMap| {
            lift(
                map,
                &priors,
                &p,
                &LiftInput {
                    face: &face,
                    bbox_px,
                    sensor_pose: pose,
                    camera_offset_z_m: 0.235,
                    label,
                },
            )
            .outcome
        };
        // Quiet: the right noun at the right size.
        assert!(matches!(
            run(bbox_px, "chair", &map),
            LiftOutcome::Measured(_)
        ));
        // Implied size: the same box called a cup is far too big.
        assert!(matches!(
            run(bbox_px, "cup", &map),
            LiftOutcome::Gated(Gate::ImpliedSize { .. })
        ));
        // Elevation floor: a box low in the image, below -15 degrees.
        assert!(matches!(
            run([300.0, 560.0, 340.0, 600.0], "chair", &map),
            LiftOutcome::Gated(Gate::ElevationFloor { .. })
        ));
        // Empty cone: nothing in the map along that bearing (upwards, no ceiling).
        assert!(matches!(
            run([300.0, 60.0, 340.0, 100.0], "chair", &map),
            LiftOutcome::Gated(Gate::EmptyCone { .. })
        ));
    }
}
