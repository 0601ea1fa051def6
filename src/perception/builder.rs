//! The perception process: at 2 Hz of platform time, the panorama's faces go through the detector;
//! each admitted detection's mask selects the scan points that project into it; those points are
//! split into surfaces along the range and the nearest surface with enough returns is the object;
//! the observation is fused into the object graph by identity (paper, Methodology "Perception";
//! Experimental Setup: score floor 0.4, NMS 0.5, mask IoU 0.8, at least 10 on-surface returns,
//! a 0.3 m novel-viewpoint gate, a prior of 100 indoor classes).
//!
//! [`mask_lift`] is pure, on the mask geometry of [`super::mask`]; [`Perception`] holds the
//! detector, the vocabulary and the tick state, and is driven by the session: in simulation in
//! lockstep with platform time (every tick completes before time moves on, so nothing is skipped;
//! ARCHITECTURE invariant 8).

use std::collections::VecDeque;

use serde::Serialize;

use crate::contract::{Detection, Detector, DetectorError, Image, LabelMatcher, Segmenter};
use crate::geometry::camera::Gnomonic;
use crate::geometry::{Bearing, Pose, Vec2, Vec3, ViewExtent, fit_box};
use crate::handle::Handle;
use crate::world::graph::{Observation, Provenance};
use crate::world::state::{StampedImage, WorldState};

use super::faces::{FaceParams, faces};
use super::lift::{FrustumPoint, LiftParams, frustum_points, view_extent_between};
use super::mask::{dedup_masks, detection_mask, reaches_deeper, within_band};
use super::segment::segment_detections;
use super::size_prior::SizePriors;
use super::vocab::{Placement, Vocabulary, prior_classes};

/// Thresholds of the perception process; the configuration's `[perception]` section. Defaults are
/// the paper's (Experimental Setup) where it gives one, else ours.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionParams {
    /// Run the perception process at all; off, the graph grows only by `ground`. On.
    pub enabled: bool,
    /// Tick period in platform time (s). 0.5: the paper's 2 Hz perception loop.
    pub tick_s: f64,
    /// Detector score floor for admission (paper: 0.4).
    pub admission_score: f64,
    /// The floor `verify_present` lowers a class to (ours: 0.15; the paper lowers without a number).
    pub verify_score: f64,
    /// Two detections in one face whose masks overlap by more than this IoU are one object; the
    /// higher score keeps it (paper: mask IoU 0.8).
    pub mask_iou: f64,
    /// Fewest returns on the object's surface for an observation (paper: 10).
    pub min_surface_returns: usize,
    /// The same for `verify_present`'s re-check, which also lifts with the accumulated scan. 4: ours.
    pub verify_min_returns: usize,
    /// A frame from within this distance of the last processed pose adds nothing new (paper: 0.3 m).
    pub novel_viewpoint_m: f64,
    /// Without a segmentation mask the box is eroded by this fraction of its width and height on
    /// each side, so its corners (background) select no points. 0.15: ours.
    pub box_erode_fraction: f64,
    /// A gap along the range larger than this splits a mask's points into surfaces; the nearest
    /// surface with enough returns is the object, the rest is what lies behind it (m). 0.3: ours.
    pub surface_gap_m: f64,
    /// Visibility from the camera: the mask's points are bucketed in cells of this many pixels, and
    /// only those within `visible_depth_m` of their cell's nearest return are kept. The lidar sits
    /// below the camera, so it sees past an object's edge what the camera sees as the object: without
    /// this, the desk behind a chair joins the chair. 16 px: ours.
    pub visible_cell_px: u32,
    /// See `visible_cell_px` (m). 0.15: ours.
    pub visible_depth_m: f64,
    /// Depth edges: a surface whose returns all project within this many pixels of the mask's
    /// border (chessboard distance; 1 is the border ring) is the neighbour the mask borders, not the
    /// object: at a depth edge a nearer object's returns project a pixel or two into the mask (the
    /// corner of a sofa beside a plant seen past it). Such a surface is skipped when the mask reaches
    /// deeper than this; 0 keeps every surface. 2 px: ours.
    pub edge_band_px: u32,
    /// A detection is lifted with the sweeps stamped within this window before the image (s): the
    /// returns seen from about where the image was taken, so what the object hides (the wall behind,
    /// seen from elsewhere) cannot join it. Fusion across frames gathers the other sides. 0.5: ours,
    /// one perception tick.
    pub sweep_window_s: f64,
    /// Points farther than this from the camera are not lifted: beyond it a detection is too small
    /// to measure reliably (m). 10: ours.
    pub max_range_m: f64,
    /// Points less than this above the floor are floor (m): `[lift] floor_clearance_m`, not a key of
    /// its own (filled by [`PerceptionParams::with_lift`]).
    #[serde(skip)]
    pub floor_clearance_m: f64,
    /// Sensor height above the floor (m): the floor lies at `sensor z - this`. `[lift]
    /// sensor_height_m`, not a key of its own (filled by [`PerceptionParams::with_lift`]).
    #[serde(skip)]
    pub sensor_height_m: f64,
    /// A lifted cluster larger than the class's prior maximum times this is mask bleed, not the
    /// object. 2.0: as the lift's `size_slack`.
    pub size_slack: f64,
    /// Run the graph's merge pass every this many processed frames. 10: ours.
    pub merge_every: u32,
    /// Processed frames kept for `verify_present` to re-check. 6: ours.
    pub recent_frames: usize,
}

impl Default for PerceptionParams {
    fn default() -> Self {
        let lift = LiftParams::default();
        Self {
            enabled: true,
            tick_s: 0.5,
            admission_score: 0.4,
            verify_score: 0.15,
            mask_iou: 0.8,
            min_surface_returns: 10,
            verify_min_returns: 4,
            novel_viewpoint_m: 0.3,
            box_erode_fraction: 0.15,
            surface_gap_m: 0.3,
            visible_cell_px: 16,
            visible_depth_m: 0.15,
            edge_band_px: 2,
            sweep_window_s: 0.5,
            max_range_m: 10.0,
            size_slack: 2.0,
            merge_every: 10,
            floor_clearance_m: lift.floor_clearance_m,
            sensor_height_m: lift.sensor_height_m,
            recent_frames: 6,
        }
    }
}

impl PerceptionParams {
    /// These thresholds with the floor taken from the lift's (`[lift] floor_clearance_m` and
    /// `sensor_height_m`): one floor for `ground` and the perception process.
    pub fn with_lift(self, lift: &LiftParams) -> Self {
        Self {
            floor_clearance_m: lift.floor_clearance_m,
            sensor_height_m: lift.sensor_height_m,
            ..self
        }
    }
}

/// Running counts, for the trace, `nav://graph` and the note's figures.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct PerceptionStats {
    /// Ticks that came due.
    pub ticks: u64,
    /// Frames run through the detector.
    pub processed: u64,
    /// Frames skipped by the novel-viewpoint gate.
    pub skipped_viewpoint: u64,
    /// Ticks with no new camera frame (live only: the platform had nothing newer).
    pub skipped_stale: u64,
    /// Detections reported / admitted by the per-class threshold / lifted into observations.
    pub detections: u64,
    pub admitted: u64,
    pub lifted: u64,
    /// Admitted detections refused: too few surface returns, or an implausible size.
    pub too_few_returns: u64,
    pub implausible_size: u64,
    /// Observations that minted a record / updated one; records merged away.
    pub minted: u64,
    pub updated: u64,
    pub merged: u64,
    /// Detector failures (the frame is skipped; the error is logged).
    pub detector_errors: u64,
    /// Masks the segmentation stage gave; its failures (the face keeps eroded boxes).
    pub segmented: u64,
    pub segmenter_errors: u64,
}

/// A detection lifted onto the scan: the points of its nearest surface.
#[derive(Debug, Clone, PartialEq)]
pub struct MaskLift {
    pub support: Vec<Vec3>,
    /// Median range of the surface from the camera (m).
    pub range_m: f64,
    pub bearing: Bearing,
    pub view: ViewExtent,
}

/// Why an admitted detection made no observation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MaskReject {
    TooFewReturns { found: usize, needed: usize },
    ImpliedSize { size_m: f64, max_m: f64 },
}

/// The points the camera can see: bucketed in cells of `cell_px` pixels, only those within
/// `depth_m` of their cell's nearest return. The lidar sits below the camera (0.235 m on the
/// challenge robot), so it sees past an object's lower edge what the camera sees as the object:
/// the desk top behind a monitor, the desk behind a chair. `cell_px` 0 keeps every point.
pub fn visible_from_camera(
    points: &[FrustumPoint],
    cell_px: u32,
    depth_m: f64,
) -> impl Iterator<Item = &FrustumPoint> {
    let cell = cell_px.max(1) as f64;
    let key = move |f: &FrustumPoint| {
        (
            (f.px.0 / cell).floor() as i64,
            (f.px.1 / cell).floor() as i64,
        )
    };
    let mut nearest: std::collections::HashMap<(i64, i64), f64> = std::collections::HashMap::new();
    for f in points {
        let e = nearest.entry(key(f)).or_insert(f64::INFINITY);
        *e = e.min(f.range_m);
    }
    points.iter().filter(move |f| {
        cell_px == 0
            || nearest
                .get(&key(f))
                .is_none_or(|n| f.range_m - n <= depth_m)
    })
}

/// One return in a mask: its range from the camera, the point, and its pixel.
type MaskReturn = (f64, Vec3, (f64, f64));

/// Lift one detection: the accumulated scan's points projecting into its mask (the face seen from
/// the sensor `pose` at the image's stamp), off the floor, split into surfaces along the range; the
/// nearest surface with at least `min_surface_returns` is the object.
pub fn mask_lift(
    map: &crate::world::scan_map::ScanMap,
    face: &Gnomonic,
    pose: &Pose,
    camera_offset_z_m: f64,
    det: &Detection,
    priors: &SizePriors,
    params: &PerceptionParams,
) -> Result<MaskLift, MaskReject> {
    let origin = pose.position() + Vec3::new(0.0, 0.0, camera_offset_z_m);
    let mask = detection_mask(det, params.box_erode_fraction);
    let floor_m = pose.z - params.sensor_height_m;
    // A flat class (a rug) has its returns at the floor's height: for it the floor inside the mask
    // is the object, up to the class's height; for every other class the floor is discarded.
    let prior = priors.range_for(&det.label);
    let heights = prior.return_heights(floor_m, params.floor_clearance_m);
    let in_mask: Vec<FrustumPoint> =
        frustum_points(map, face, pose, origin, det.bbox_px, params.max_range_m)
            .into_iter()
            .filter(|f| heights.contains(&f.point.z) && mask.contains(f.px.0 as i64, f.px.1 as i64))
            .collect();
    let mut pts: Vec<MaskReturn> =
        visible_from_camera(&in_mask, params.visible_cell_px, params.visible_depth_m)
            .map(|f| (f.range_m, f.point, f.px))
            .collect();
    // A surface only on the mask's border band borders the object in the image (a depth edge).
    // Evaluated lazily: the band test stops at a surface's first interior return.
    let band = i64::from(params.edge_band_px);
    let edge_only = |s: &[MaskReturn]| {
        band > 0
            && s.iter()
                .all(|(_, _, px)| within_band(&mask, px.0 as i64, px.1 as i64, band))
            && reaches_deeper(&mask, band)
    };
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let needed = params.min_surface_returns.max(1);
    // A surface also ends where it runs deeper than the class can be: a cup's returns cannot span
    // a metre of range, so the table top behind it is not the cup.
    let max_depth_m = prior.max_m;
    let mut start = 0;
    let mut surface: Option<&[MaskReturn]> = None;
    for i in 1..=pts.len() {
        let split = i == pts.len()
            || pts[i].0 - pts[i - 1].0 > params.surface_gap_m
            || pts[i].0 - pts[start].0 > max_depth_m;
        if split {
            if i - start >= needed && !edge_only(&pts[start..i]) {
                surface = Some(&pts[start..i]);
                break;
            }
            start = i;
        }
    }
    let Some(surface) = surface else {
        return Err(MaskReject::TooFewReturns {
            found: pts.len(),
            needed,
        });
    };
    let support: Vec<Vec3> = surface.iter().map(|(_, p, _)| *p).collect();
    let fitted = fit_box(&support);
    let size_m = fitted.size.x.max(fitted.size.y);
    let max_m = prior.max_m * params.size_slack;
    if size_m > max_m {
        return Err(MaskReject::ImpliedSize { size_m, max_m });
    }
    let range_m = surface[(surface.len() - 1) / 2].0;
    let [x0, y0, x1, y1] = det.bbox_px;
    let axis = face
        .direction_of((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        .rotated_z(pose.yaw_rad)
        .normalized();
    let bearing = Bearing {
        origin,
        azimuth_rad: axis.y.atan2(axis.x),
        elevation_rad: axis.z.clamp(-1.0, 1.0).asin(),
    };
    // The visible surfaces' horizontal spread from the camera (5th to 95th percentile: a stray
    // return must not set it) cuts the box's edge rays where they meet the object.
    let mut horizontal: Vec<f64> = support
        .iter()
        .map(|p| p.xy().distance(origin.xy()))
        .collect();
    horizontal.sort_by(f64::total_cmp);
    let at = |q: f64| horizontal[((horizontal.len() - 1) as f64 * q).round() as usize];
    let mut view = view_extent_between(face, origin, det.bbox_px, at(0.05), at(0.95));
    prior.bound_flat_view(&mut view, floor_m);
    Ok(MaskLift {
        support,
        range_m,
        bearing,
        view,
    })
}

/// What one processed frame did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FrameReport {
    /// Records observed (minted or updated), in detection order, with their class and score.
    pub observed: Vec<(Handle, String, f64)>,
}

/// A class restriction for re-checking frames (`verify_present`).
#[derive(Debug, Clone, Copy)]
pub struct Only<'a> {
    pub class: &'a str,
}

impl Only<'_> {
    /// A re-check looks harder: the accumulated scan (every return, not only the recent sweeps)
    /// and `verify_min_returns`, since a small object far away has few returns on it.
    fn relaxed(&self) -> bool {
        true
    }
}

/// The perception process's state.
pub struct Perception {
    pub params: PerceptionParams,
    detector: Box<dyn Detector>,
    /// The optional segmentation stage (`perception::segment`).
    segmenter: Option<Box<dyn Segmenter>>,
    vocab: Vocabulary,
    last_viewpoint: Option<Vec2>,
    last_stamp_ns: Option<u64>,
    next_tick_ns: u64,
    frames_since_merge: u32,
    recent: VecDeque<StampedImage>,
    pub stats: PerceptionStats,
}

impl std::fmt::Debug for Perception {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Perception")
            .field("detector", &self.detector.name())
            .field("classes", &self.vocab.classes().len())
            .field("stats", &self.stats)
            .finish()
    }
}

impl Perception {
    /// A process around `detector`. An open-vocabulary detector starts on the 100-class prior; a
    /// fixed one on its baked classes.
    pub fn new(
        mut detector: Box<dyn Detector>,
        params: PerceptionParams,
    ) -> Result<Self, DetectorError> {
        let vocab = if detector.vocabulary_fixed() {
            Vocabulary::new(detector.vocabulary())
        } else {
            let v = Vocabulary::new(prior_classes());
            detector.set_vocabulary(&v.classes())?;
            v
        };
        Ok(Perception {
            params,
            detector,
            segmenter: None,
            vocab,
            last_viewpoint: None,
            last_stamp_ns: None,
            next_tick_ns: 0,
            frames_since_merge: 0,
            recent: VecDeque::new(),
            stats: PerceptionStats::default(),
        })
    }

    /// Add the segmentation stage: detections without a mask get one from `segmenter`.
    pub fn with_segmenter(mut self, segmenter: Option<Box<dyn Segmenter>>) -> Self {
        self.segmenter = segmenter;
        self
    }

    pub fn detector_name(&self) -> &str {
        self.detector.name()
    }

    pub fn vocabulary(&self) -> &Vocabulary {
        &self.vocab
    }

    fn tick_ns(&self) -> u64 {
        ((self.params.tick_s * 1e9) as u64).max(1)
    }

    /// Whether a tick is due at platform time `now_ns`; if so, the next is scheduled.
    pub fn take_tick(&mut self, now_ns: u64) -> bool {
        if now_ns < self.next_tick_ns {
            return false;
        }
        let t = self.tick_ns();
        self.next_tick_ns = (now_ns / t + 1) * t;
        self.stats.ticks += 1;
        true
    }

    /// Whether `here` is within the novel-viewpoint gate of the last processed pose.
    pub fn too_close(&self, here: Vec2) -> bool {
        self.last_viewpoint
            .is_some_and(|p| p.distance(here) < self.params.novel_viewpoint_m)
    }

    /// Run one tick on the newest image: the novel-viewpoint gate, then [`Perception::process`].
    pub fn tick(
        &mut self,
        world: &mut WorldState,
        faces_params: &FaceParams,
        camera_offset_z_m: f64,
        priors: &SizePriors,
    ) -> FrameReport {
        let Some(img) = world.image.clone() else {
            self.stats.skipped_stale += 1;
            return FrameReport::default();
        };
        if self.last_stamp_ns == Some(img.stamp_ns) {
            self.stats.skipped_stale += 1;
            return FrameReport::default();
        }
        let here = img.pose.xy();
        if self.too_close(here) {
            self.stats.skipped_viewpoint += 1;
            return FrameReport::default();
        }
        self.last_viewpoint = Some(here);
        self.last_stamp_ns = Some(img.stamp_ns);
        let report = self.process(world, &img, faces_params, camera_offset_z_m, priors, None);
        self.recent.push_back(img);
        while self.recent.len() > self.params.recent_frames.max(1) {
            self.recent.pop_front();
        }
        self.frames_since_merge += 1;
        if self.frames_since_merge >= self.params.merge_every.max(1) {
            self.frames_since_merge = 0;
            self.stats.merged += world.graph.merge_pass().len() as u64;
        }
        report
    }

    /// Detect, lift and fuse one frame (no gate). `only` restricts to one class (re-checks).
    pub fn process(
        &mut self,
        world: &mut WorldState,
        img: &StampedImage,
        faces_params: &FaceParams,
        camera_offset_z_m: f64,
        priors: &SizePriors,
        only: Option<Only<'_>>,
    ) -> FrameReport {
        let mut report = FrameReport::default();
        let Ok(cut) = faces(&img.image, faces_params) else {
            self.stats.detector_errors += 1;
            return report;
        };
        self.stats.processed += 1;
        let floor = self.vocab.lowest_admission(self.params.admission_score);
        let window_ns = (self.params.sweep_window_s * 1e9) as u64;
        let relaxed = only.is_some_and(|o| o.relaxed());
        let visible = (!relaxed).then(|| {
            world.sweeps_map(
                img.stamp_ns.saturating_sub(window_ns),
                img.stamp_ns + 100_000_000,
            )
        });
        let mut lift_params = self.params;
        if relaxed {
            lift_params.min_surface_returns = self.params.verify_min_returns;
        }
        for face in &cut {
            let image = Image {
                width: face.width(),
                height: face.height(),
                rgb: face.rgb.clone(),
            };
            let dets = match self.detector.detect(&image, img.stamp_ns, floor) {
                Ok(d) => d,
                Err(e) => {
                    self.stats.detector_errors += 1;
                    tracing::warn!(detector = self.detector.name(), error = %e, "detection failed; face skipped");
                    continue;
                }
            };
            self.stats.detections += dets.len() as u64;
            let mut admitted: Vec<Detection> = dets
                .into_iter()
                .filter(|d| only.is_none_or(|o| o.class == d.label))
                .filter(|d| d.score >= self.vocab.admission(&d.label, self.params.admission_score))
                .collect();
            if let Some(seg) = self.segmenter.as_mut() {
                match segment_detections(seg.as_mut(), &image, &mut admitted) {
                    Ok(n) => self.stats.segmented += n as u64,
                    Err(e) => {
                        self.stats.segmenter_errors += 1;
                        tracing::warn!(segmenter = seg.name(), error = %e, "segmentation failed; boxes eroded");
                    }
                }
            }
            let admitted = dedup_masks(
                admitted,
                self.params.mask_iou,
                self.params.box_erode_fraction,
            );
            self.stats.admitted += admitted.len() as u64;
            // One face's detections are one pass: fused jointly, at most one to a record.
            let mut pass: Vec<(Observation, String, f64)> = Vec::new();
            for d in admitted {
                match mask_lift(
                    visible.as_ref().unwrap_or(&world.scan_map),
                    &face.model,
                    &img.pose,
                    camera_offset_z_m,
                    &d,
                    priors,
                    &lift_params,
                ) {
                    Ok(l) => {
                        self.stats.lifted += 1;
                        let mut obs = Observation::measured(
                            &d.label,
                            d.score,
                            l.support,
                            img.stamp_ns,
                            Provenance::Detector,
                        );
                        obs.bearing = Some(l.bearing);
                        obs.view = Some(l.view);
                        (obs.max_depth_m, obs.max_size_m) =
                            priors.range_for(&d.label).fusion_limits();
                        pass.push((obs, d.label.clone(), d.score));
                    }
                    Err(MaskReject::TooFewReturns { .. }) => self.stats.too_few_returns += 1,
                    Err(MaskReject::ImpliedSize { .. }) => self.stats.implausible_size += 1,
                }
            }
            let before = world.graph.len();
            let (observations, labels): (Vec<Observation>, Vec<(String, f64)>) = pass
                .into_iter()
                .map(|(o, label, score)| (o, (label, score)))
                .unzip();
            let n = observations.len();
            let handles = world.graph.observe_pass(observations);
            let minted = world.graph.len().saturating_sub(before);
            self.stats.minted += minted as u64;
            self.stats.updated += n.saturating_sub(minted) as u64;
            for (h, (label, score)) in handles.into_iter().zip(labels) {
                report.observed.push((h, label, score));
            }
        }
        report
    }

    /// `expand_vocab`: place the phrase's classes; the detector takes the new vocabulary.
    pub fn expand(
        &mut self,
        phrase: &str,
        matcher: &dyn LabelMatcher,
    ) -> Result<Vec<Placement>, DetectorError> {
        let fixed = self
            .detector
            .vocabulary_fixed()
            .then(|| self.detector.vocabulary());
        let before = self.vocab.clone();
        let placed = self.vocab.place(phrase, matcher, fixed.as_deref());
        if placed.iter().any(|p| matches!(p, Placement::Added { .. }))
            && let Err(e) = self.detector.set_vocabulary(&self.vocab.classes())
        {
            self.vocab = before;
            return Err(e);
        }
        Ok(placed)
    }

    /// `verify_present`: lower the class's admission threshold and re-check the recent frames for
    /// it. Returns the records observed, with their scores.
    pub fn verify(
        &mut self,
        class: &str,
        world: &mut WorldState,
        faces_params: &FaceParams,
        camera_offset_z_m: f64,
        priors: &SizePriors,
    ) -> (FrameReport, usize) {
        self.vocab.lower(class, self.params.verify_score);
        let frames: Vec<StampedImage> = self.recent.iter().cloned().collect();
        let mut all = FrameReport::default();
        for img in &frames {
            let r = self.process(
                world,
                img,
                faces_params,
                camera_offset_z_m,
                priors,
                Some(Only { class }),
            );
            all.observed.extend(r.observed);
        }
        (all, frames.len())
    }

    /// A new question: the vocabulary back to its prior.
    pub fn reset_question(&mut self) -> Result<(), DetectorError> {
        self.vocab.reset();
        if !self.detector.vocabulary_fixed() {
            self.detector.set_vocabulary(&self.vocab.classes())?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contract::Mask;
    use crate::geometry::OrientedBox;
    use crate::world::scan_map::{ScanMap, ScanMapParams};

    fn det(label: &str, score: f64, bbox_px: [f64; 4]) -> Detection {
        Detection {
            label: label.into(),
            score,
            bbox_px,
            mask: None,
        }
    }

    /// A box's visible faces as accumulated returns, plus a wall behind it.
    fn scene_map(obj: &OrientedBox) -> ScanMap {
        let mut map = ScanMap::new(ScanMapParams::default());
        let step = 0.03;
        let (l, w, h) = (obj.size.x, obj.size.y, obj.size.z);
        let (nx, ny, nz) = ((l / step) as i32, (w / step) as i32, (h / step) as i32);
        for i in 0..=nx {
            for j in 0..=ny {
                for k in 0..=nz {
                    if i == 0 || i == nx || j == 0 || j == ny || k == nz {
                        let local = Vec2::new(
                            -l / 2.0 + i as f64 * l / nx as f64,
                            -w / 2.0 + j as f64 * w / ny as f64,
                        );
                        let p = obj.centre.xy() + local.rotated(obj.yaw_rad);
                        let z = obj.z_min() + k as f64 * h / nz as f64;
                        map.insert([p.x as f32, p.y as f32, z as f32]);
                    }
                }
            }
        }
        // The wall 2 m behind, and the floor.
        for j in -60..60 {
            for k in 0..50 {
                map.insert([obj.centre.x as f32 + 2.0, j as f32 * 0.05, k as f32 * 0.05]);
            }
        }
        for i in 0..120 {
            for j in -60..60 {
                map.insert([i as f32 * 0.05, j as f32 * 0.05, 0.0]);
            }
        }
        map
    }

    /// A chair 3 m ahead of the sensor at the origin, the scanned scene round it, the face looking
    /// at it, the pose and the camera's origin.
    fn chair_from_the_origin() -> (OrientedBox, ScanMap, Gnomonic, Pose, Vec3) {
        let chair = OrientedBox::new(Vec3::new(3.0, 0.2, 0.45), Vec3::new(0.5, 0.5, 0.9), 0.2);
        let map = scene_map(&chair);
        let face = Gnomonic {
            yaw_rad: 0.0,
            fov_rad: 110f64.to_radians(),
            size: 640,
        };
        let pose = Pose::new(0.0, 0.0, 0.75, 0.0);
        let origin = pose.position() + Vec3::new(0.0, 0.0, 0.235);
        (chair, map, face, pose, origin)
    }

    fn project(face: &Gnomonic, origin: Vec3, b: &OrientedBox) -> [f64; 4] {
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
    fn a_flat_class_keeps_the_floor_inside_its_mask() {
        let (_, map, face, pose, origin) = chair_from_the_origin();
        // A rug's patch of floor in front of the chair.
        let patch = OrientedBox::new(Vec3::new(1.5, 0.0, 0.01), Vec3::new(1.0, 1.0, 0.02), 0.0);
        let bbox_px = project(&face, origin, &patch);
        let (priors, p) = (SizePriors::builtin(), PerceptionParams::default());
        let rug = mask_lift(
            &map,
            &face,
            &pose,
            0.235,
            &det("rug", 0.9, bbox_px),
            &priors,
            &p,
        )
        .expect("the rug's floor returns are its support");
        assert!(rug.support.len() >= p.min_surface_returns);
        assert!(
            rug.support.iter().all(|q| q.z.abs() < 0.05),
            "support at the floor"
        );
        assert!(
            rug.view.z_max <= 0.04 + p.floor_clearance_m,
            "{:?}",
            rug.view
        );
        // Any other class there sees only floor, which is discarded.
        assert!(matches!(
            mask_lift(
                &map,
                &face,
                &pose,
                0.235,
                &det("box", 0.9, bbox_px),
                &priors,
                &p
            ),
            Err(MaskReject::TooFewReturns { .. })
        ));
    }

    #[test]
    fn a_box_mask_lifts_the_object_not_the_wall_behind() {
        let (chair, map, face, pose, origin) = chair_from_the_origin();
        let d = det("chair", 0.9, project(&face, origin, &chair));
        let p = PerceptionParams::default();
        let l =
            mask_lift(&map, &face, &pose, 0.235, &d, &SizePriors::builtin(), &p).expect("lifted");
        assert!(l.support.len() >= p.min_surface_returns);
        assert!(
            l.support.iter().all(|q| q.x < chair.centre.x + 0.6),
            "no wall points"
        );
        assert!((l.range_m - 3.05).abs() < 0.35, "range {}", l.range_m);
        // Nothing there: too few returns.
        let empty = det("chair", 0.9, [10.0, 10.0, 40.0, 40.0]);
        assert!(matches!(
            mask_lift(
                &map,
                &face,
                &pose,
                0.235,
                &empty,
                &SizePriors::builtin(),
                &p
            ),
            Err(MaskReject::TooFewReturns { .. })
        ));
    }

    #[test]
    fn a_nearer_surface_on_the_mask_border_is_the_neighbour_not_the_object() {
        let (chair, mut map, face, pose, origin) = chair_from_the_origin();
        let [x0, y0, x1, y1] = project(&face, origin, &chair);
        let mut d = det("chair", 0.9, [x0, y0, x1, y1]);
        let (mx, my) = (x0.floor() as u32, y0.floor() as u32);
        d.mask = Some(Mask::rect(
            mx,
            my,
            (x1.ceil() - x0.floor()) as u32,
            (y1.ceil() - y0.floor()) as u32,
        ));
        // The edge of a nearer object beside the chair, 2 m away: its returns project into the
        // mask's border column, one every 4 px down the mask.
        let mut y = my as f64 + 4.5;
        while y < y1 - 4.0 {
            let dir = face.direction_of(mx as f64 + 0.5, y);
            let p = origin + dir * (2.0 / dir.xy().norm());
            map.insert([p.x as f32, p.y as f32, p.z as f32]);
            y += 4.0;
        }
        let priors = SizePriors::builtin();
        let p = PerceptionParams::default();
        let lifted = mask_lift(&map, &face, &pose, 0.235, &d, &priors, &p).expect("lifted");
        assert!(
            (lifted.range_m - 3.05).abs() < 0.35,
            "the chair, not the edge beside it: range {}",
            lifted.range_m
        );
        // Without the rule the edge is the nearest surface with enough returns.
        let off = PerceptionParams {
            edge_band_px: 0,
            ..PerceptionParams::default()
        };
        let edge = mask_lift(&map, &face, &pose, 0.235, &d, &priors, &off).expect("lifted");
        assert!(
            (edge.range_m - 2.0).abs() < 0.1,
            "the edge's returns: range {}",
            edge.range_m
        );
    }
}
