//! The ground pipeline: a phrase and the current panorama to object records. The panorama is cut
//! into gnomonic faces ([`cut_faces`]), every face goes to the VLM at once ([`ask_faces`]), each box
//! the VLM returns is lifted with the accumulated lidar scan and fused into the object graph
//! ([`lift_answers`]: a measured box, or an unmeasured bearing with the gate that refused it), and
//! records of the phrase's class seen earlier are gathered for the answer ([`earlier_seen`]).
//!
//! The navigator (`crate::nav::Navigator::ground`) drives the stages, holding the platform and the
//! trace; the stages themselves take values and the world's parts, and do no IO except the VLM
//! request behind the [`Grounder`] trait.

use std::collections::BTreeMap;
use std::collections::btree_map::Entry;

use crate::contract::vlm::VlmBox;
use crate::contract::{Image, LabelMatcher};
use crate::geometry::{Bearing, Pose, wrap_angle};
use crate::handle::Handle;
use crate::world::graph::{ObjectGraph, ObjectRecord, Observation, Provenance, normalise_label};
use crate::world::scan_map::ScanMap;

use super::faces::{Face, FaceError, FaceParams, faces};
use super::grounder::{GroundError, Grounder};
use super::lift::{
    Gate, Lift, LiftInput, LiftOutcome, LiftParams, RangeSource, lift, lift_at_model_range,
};
use super::size_prior::SizePriors;
use super::vocab::class_phrases;

/// Two unmeasured sightings of one label closer in azimuth than this are one thing seen in two
/// overlapping faces (degrees).
const SAME_UNMEASURED_AZIMUTH_DEG: f64 = 3.0;

/// Why a stage of the pipeline failed.
#[derive(Debug, thiserror::Error)]
pub enum GroundStageError {
    /// The panorama could not be cut into faces.
    #[error("{0}")]
    Faces(FaceError),
    /// A face could not be encoded in the grounder's format.
    #[error("{0}")]
    Encoding(FaceError),
    /// The VLM failed on a face.
    #[error(transparent)]
    Vlm(GroundError),
}

/// What one call learnt about a candidate, beyond its record.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sighting {
    pub handle: Handle,
    pub confidence: f64,
    /// Cone-median range from the camera (measured candidates).
    pub range_m: Option<f64>,
    pub bearing: Bearing,
    /// Why an unmeasured candidate was not measured (a gate's code).
    pub gate: Option<&'static str>,
    /// The face it was seen in (0 = forward, counter-clockwise).
    pub face: u32,
}

/// The panorama's faces.
pub fn cut_faces(panorama: &Image, params: &FaceParams) -> Result<Vec<Face>, GroundStageError> {
    faces(panorama, params).map_err(GroundStageError::Faces)
}

/// Ask the VLM about every face at once; the answers come back in face order, so what follows
/// does not depend on which reply came first.
pub async fn ask_faces(
    grounder: &dyn Grounder,
    phrase: &str,
    faces: &[Face],
) -> Result<Vec<Vec<VlmBox>>, GroundStageError> {
    let format = grounder.face_format();
    let mut encoded = Vec::with_capacity(faces.len());
    for f in faces {
        encoded.push(f.encode(format).map_err(GroundStageError::Encoding)?);
    }
    let answers =
        futures::future::join_all(encoded.iter().map(|e| grounder.ground(phrase, e))).await;
    let mut per_face = Vec::with_capacity(answers.len());
    for a in answers {
        per_face.push(a.map_err(GroundStageError::Vlm)?);
    }
    Ok(per_face)
}

/// Where the lift measures from: the scan, the size priors, the thresholds and the camera mount.
pub struct LiftContext<'a> {
    pub scan_map: &'a ScanMap,
    pub priors: &'a SizePriors,
    pub params: &'a LiftParams,
    /// Camera height above the sensor (m).
    pub camera_offset_z_m: f64,
}

/// Lift every box of `per_face` (answers for `faces`, in order) from `sensor_pose` and fuse it into
/// `graph`: a measured box as a measured observation, a gated one as an unmeasured bearing (one
/// handle for the same thing seen in two overlapping faces). The sightings come back in the order
/// their handles first appeared, one per handle.
pub fn lift_answers(
    graph: &mut ObjectGraph,
    ctx: &LiftContext,
    faces: &[Face],
    per_face: &[Vec<VlmBox>],
    sensor_pose: Pose,
    stamp_ns: u64,
) -> Vec<Sighting> {
    let mut order: Vec<Handle> = Vec::new();
    let mut info: BTreeMap<Handle, Sighting> = BTreeMap::new();
    let mut unmeasured_seen: Vec<(String, Bearing, Handle)> = Vec::new();
    for (face, boxes) in faces.iter().zip(per_face) {
        for b in boxes {
            let input = LiftInput {
                face: &face.model,
                bbox_px: b.bbox_2d,
                sensor_pose,
                camera_offset_z_m: ctx.camera_offset_z_m,
                label: &b.label,
            };
            let l = match (ctx.params.range_source, b.distance_m) {
                (RangeSource::Lidar, _) => lift(ctx.scan_map, ctx.priors, ctx.params, &input),
                (RangeSource::Model, Some(d)) if d.is_finite() && d > 0.0 => {
                    lift_at_model_range(ctx.params, &input, d)
                }
                (RangeSource::Model, _) => Lift {
                    bearing: lift_at_model_range(ctx.params, &input, 1.0).bearing,
                    outcome: LiftOutcome::Gated(Gate::NoModelRange),
                },
            };
            let (handle, range_m, gate) = match &l.outcome {
                LiftOutcome::Measured(m) if m.bbox.is_some() => {
                    let mut obs = Observation::measured(
                        &b.label,
                        b.confidence,
                        m.support.clone(),
                        stamp_ns,
                        Provenance::Ground,
                    );
                    obs.bearing = Some(l.bearing);
                    obs.view = Some(m.view);
                    // The class's limits, as the detector's observations carry them: fusion
                    // pools no supports spanning more than the class can.
                    (obs.max_depth_m, obs.max_size_m) =
                        ctx.priors.range_for(&b.label).fusion_limits();
                    (graph.observe(obs), Some(m.range_m), None)
                }
                other => {
                    let gate = match other {
                        LiftOutcome::Gated(g) => Some(g.code()),
                        LiftOutcome::Measured(_) => Some("too_few_points"),
                    };
                    let label = normalise_label(&b.label);
                    let dup = unmeasured_seen.iter().find(|(lab, br, _)| {
                        *lab == label
                            && wrap_angle(br.azimuth_rad - l.bearing.azimuth_rad).abs()
                                < SAME_UNMEASURED_AZIMUTH_DEG.to_radians()
                    });
                    let h = match dup {
                        Some((_, _, h)) => *h,
                        None => {
                            let h = graph.observe(Observation::unmeasured(
                                &b.label,
                                b.confidence,
                                l.bearing,
                                stamp_ns,
                                Provenance::Ground,
                            ));
                            unmeasured_seen.push((label, l.bearing, h));
                            h
                        }
                    };
                    (h, None, gate)
                }
            };
            if let Entry::Vacant(e) = info.entry(handle) {
                order.push(handle);
                e.insert(Sighting {
                    handle,
                    confidence: b.confidence,
                    range_m,
                    bearing: l.bearing,
                    gate,
                    face: face.index,
                });
            }
        }
    }
    order.iter().filter_map(|h| info.get(h).copied()).collect()
}

/// Records of what `phrase` names that are not among `live` (this call's sightings): a label one
/// of `live_labels` (normalised) holds, the phrase's head noun, or a class of the phrase the
/// matcher judges the same.
pub fn earlier_seen<'g>(
    graph: &'g ObjectGraph,
    phrase: &str,
    live: &[Handle],
    live_labels: &[String],
    matcher: &dyn LabelMatcher,
) -> Vec<&'g ObjectRecord> {
    let head = phrase
        .split_whitespace()
        .last()
        .map(normalise_label)
        .unwrap_or_default();
    let parts = class_phrases(phrase);
    graph
        .records()
        .filter(|r| !live.contains(&r.handle))
        .filter(|r| {
            let l = normalise_label(&r.label);
            live_labels.contains(&l)
                || l == head
                || l.ends_with(&format!(" {head}"))
                || parts.iter().any(|p| matcher.same(&r.label, p))
        })
        .collect()
}
