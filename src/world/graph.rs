//! The object graph: persistent records of the objects the server has seen, the only things object
//! handles name. A new measurement of an object already held updates that record (3D overlap or
//! centroid proximity, and label agreement); otherwise it mints a new record and handle. A merged
//! record's handle resolves to the survivor through the registry.
//!
//! Two detections of one detector pass (one camera face) are two objects by definition: a pass's
//! observations are assigned to records jointly, at most one to a record, and two records seen in
//! one pass are never merged ([`ObjectGraph::observe_pass`]; side-by-side chairs stay apart).
//!
//! A record's box is refitted to its accumulated, voxel-downsampled support between trimmed
//! quantiles (`geometry::fit_box_trimmed`: stray returns cannot stretch it), completed where one
//! face alone was seen; its label is the one its views mostly report (confidence votes).
//!
//! ```
//! use embodied_nav_mcp::geometry::Vec3;
//! use embodied_nav_mcp::world::graph::{FusionParams, ObjectGraph, Observation, Provenance};
//! let mut g = ObjectGraph::new(FusionParams::default());
//! let pts = vec![Vec3::new(2.0, 0.0, 0.5), Vec3::new(2.4, 0.3, 0.9), Vec3::new(2.2, 0.1, 0.1), Vec3::new(2.1, 0.25, 0.7)];
//! let a = g.observe(Observation::measured("chair", 0.9, pts.clone(), 1, Provenance::Ground));
//! let b = g.observe(Observation::measured("chair", 0.8, pts, 2, Provenance::Ground));
//! assert_eq!(a, b);
//! assert_eq!(g.get(a).map(|r| r.observations), Some(2));
//! ```

use std::collections::{BTreeMap, BTreeSet, HashSet};

use crate::contract::SharedMatcher;
use crate::geometry::{
    Bearing, OrientedBox, Vec3, ViewExtent, complete_box, fit_box, fit_box_trimmed,
    footprint_gap_m, intersection_volume, iou_3d,
};
use crate::handle::{Handle, HandleError, HandleKind, Registry};

/// Where a record's evidence came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Provenance {
    /// The perception loop's detector.
    Detector,
    /// A `ground` call's VLM box, lifted.
    Ground,
    /// Views taken by `orbit`.
    Orbit,
}

impl Provenance {
    /// Stable name for results ("detector", "ground", "orbit").
    pub fn code(&self) -> &'static str {
        match self {
            Provenance::Detector => "detector",
            Provenance::Ground => "ground",
            Provenance::Orbit => "orbit",
        }
    }
}

/// Fusion thresholds; the configuration's `[graph]` section. Defaults follow the open-vocabulary
/// mapping literature: ConceptGraphs merges at a spatial-overlap ratio of about 0.1 to 0.2 together
/// with semantic agreement; we take 3D IoU 0.1 or a centroid within 0.5 m, with the labels agreeing.
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(default, deny_unknown_fields)]
pub struct FusionParams {
    /// An observation joins a record it overlaps by at least this 3D IoU (ConceptGraphs-style: 0.1).
    pub min_iou: f64,
    /// ... or whose centroid lies within this (m). 0.5: ours.
    pub max_centroid_m: f64,
    /// Supporting points are voxel-downsampled at this edge (m). 0.03: the VLP-16's +-3 cm range
    /// noise.
    pub support_voxel_m: f64,
    /// ... and capped at this many (oldest dropped first). 4000: ours, a memory bound.
    pub max_support_points: usize,
    /// Single-view completion (`geometry::complete_box`): thinner than this along the line of sight
    /// counts as a face seen head-on (m). 0.15: as the lift's `min_depth_m`.
    pub min_depth_m: f64,
    /// ... and is given at most this much depth (m). 1.0: as the lift's `max_completed_depth_m`.
    pub max_completed_depth_m: f64,
    /// Floor height for completion: a completed box never reaches below this map-frame z (m). 0:
    /// the map frame's floor plane.
    pub floor_z_m: f64,
    /// A record's box runs between these quantiles of its support along each axis, not its
    /// extremes (`geometry::fit_box_trimmed`): range noise (VLP-16: +-3 cm) and the odd return
    /// off a neighbour or the wall behind lie in the tails. 0.02: ours (docs/experiments.md,
    /// "Settings").
    pub trim_fraction: f64,
    /// Supports with fewer points than this are fitted by their extremes (too few to trim). 50: ours.
    pub min_trim_points: usize,
    /// The merge pass also joins two records of one label whose footprints lie within this of
    /// each other (m) when the box around both is no larger than the class can be
    /// ([`ObjectRecord::max_size_m`]): one object seen in parts from views that never overlap
    /// (a long sideboard's two ends), which trimmed boxes no longer make touch. 0.1: ours.
    pub merge_gap_m: f64,
    /// ... and whose heights overlap by at least this fraction of the shorter one: parts of one
    /// object share its vertical extent, while an object standing on another (a TV on its
    /// cabinet) only touches it. 0.5: ours.
    pub merge_min_height_overlap: f64,
    /// An update or merge may not pool supports whose box (trimmed fit of the points alone, not
    /// the completion) is longer than the class can be ([`ObjectRecord::max_size_m`]) or deeper
    /// ([`ObjectRecord::max_depth_m`]) by more than this (m): two desks pushed back to back
    /// overlap once each is completed from its own side, but their measured faces lie twice a
    /// desk's depth apart; two end to end span twice its length. 0.3 m: the range noise of two
    /// opposite faces (VLP-16 +-3 cm each) and the yaw error of a partial fit.
    pub size_tolerance_m: f64,
    /// Two detections of one pass are two objects, except that one whose box has under this
    /// fraction of the volume of the record it would join (taken by the other) is a fragment of
    /// that object (a chair's leg or the top of its back, lifted apart from the rest), and joins
    /// it. 0.33: ours; a whole chair beside a record of two fused chairs has about 0.4 of its
    /// volume, the fragments that minted spurious records on the two-level fixture under 0.25.
    pub fragment_volume_fraction: f64,
    /// Two detections of one pass whose boxes share at least this fraction of the smaller one's
    /// volume are one object reported twice (a detector's duplicate box, or a mask bled over a
    /// neighbour that still holds the object), not two: the second joins the record the first
    /// took. Side-by-side objects share next to none of their volume. 0.5: ours.
    pub duplicate_overlap_fraction: f64,
}

impl Default for FusionParams {
    fn default() -> Self {
        Self {
            min_iou: 0.1,
            max_centroid_m: 0.5,
            support_voxel_m: 0.03,
            max_support_points: 4000,
            min_depth_m: 0.15,
            max_completed_depth_m: 1.0,
            floor_z_m: 0.0,
            trim_fraction: 0.02,
            min_trim_points: 50,
            merge_gap_m: 0.1,
            merge_min_height_overlap: 0.5,
            size_tolerance_m: 0.3,
            fragment_volume_fraction: 0.33,
            duplicate_overlap_fraction: 0.5,
        }
    }
}

/// One observation of an object.
#[derive(Debug, Clone, PartialEq)]
pub struct Observation {
    pub label: String,
    pub confidence: f64,
    /// Scan points on the object (empty for an unmeasured candidate).
    pub support: Vec<Vec3>,
    /// The bearing it was seen along (always known, measured or not).
    pub bearing: Option<Bearing>,
    pub stamp_ns: u64,
    pub provenance: Provenance,
    /// What the image saw of the object's height, and from where (completes one-sided boxes).
    pub view: Option<ViewExtent>,
    /// The most depth the class has (its size prior, for thin classes): a face seen head-on is
    /// completed to at most this (m).
    pub max_depth_m: Option<f64>,
    /// The class's largest plausible dimension (its size prior, m): a merge may not make more.
    pub max_size_m: Option<f64>,
}

impl Observation {
    pub fn measured(
        label: &str,
        confidence: f64,
        support: Vec<Vec3>,
        stamp_ns: u64,
        provenance: Provenance,
    ) -> Self {
        Self {
            label: label.to_string(),
            confidence,
            support,
            bearing: None,
            stamp_ns,
            provenance,
            view: None,
            max_depth_m: None,
            max_size_m: None,
        }
    }
    pub fn unmeasured(
        label: &str,
        confidence: f64,
        bearing: Bearing,
        stamp_ns: u64,
        provenance: Provenance,
    ) -> Self {
        Self {
            label: label.to_string(),
            confidence,
            support: Vec::new(),
            bearing: Some(bearing),
            stamp_ns,
            provenance,
            view: None,
            max_depth_m: None,
            max_size_m: None,
        }
    }
}

/// What the server believes about one object.
#[derive(Debug, Clone, PartialEq)]
pub struct ObjectRecord {
    pub handle: Handle,
    pub label: String,
    /// Best confidence seen for the label.
    pub confidence: f64,
    /// The fitted box, when measured.
    pub bbox: Option<OrientedBox>,
    /// The last bearing it was seen along (for unmeasured records, all we know).
    pub bearing: Option<Bearing>,
    pub support: Vec<Vec3>,
    pub observations: u32,
    pub first_seen_ns: u64,
    pub last_seen_ns: u64,
    pub provenance: BTreeSet<Provenance>,
    /// The union of the views' vertical extents and the latest viewer, for completion.
    pub view: Option<ViewExtent>,
    /// The class's depth cap for completion (see [`Observation::max_depth_m`]).
    pub max_depth_m: Option<f64>,
    /// The class's largest plausible dimension (see [`Observation::max_size_m`]).
    pub max_size_m: Option<f64>,
    /// Confidence summed per label over the observations folded in; `label` is the leader, so
    /// an object first seen under a confused class ("chair" for an armchair) takes the class its
    /// views mostly report.
    pub label_votes: BTreeMap<String, f64>,
    /// The detector passes that saw it (the newest [`MAX_PASSES_KEPT`], ascending): two records
    /// sharing one were two detections of one pass, so two objects.
    pub passes: Vec<u64>,
}

/// Passes kept per record for the two-objects test. 256: ours, a memory bound; at 2 Hz with four
/// faces a record seen in every pass keeps the last half minute, and two neighbours are seen
/// together again whenever both are in view.
pub const MAX_PASSES_KEPT: usize = 256;

/// Whether two ascending pass lists share a pass.
fn share_a_pass(a: &[u64], b: &[u64]) -> bool {
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        match a[i].cmp(&b[j]) {
            std::cmp::Ordering::Equal => return true,
            std::cmp::Ordering::Less => i += 1,
            std::cmp::Ordering::Greater => j += 1,
        }
    }
    false
}

/// `a` and `b` (ascending) as one ascending list without repeats, the newest `MAX_PASSES_KEPT`.
fn union_passes(a: &[u64], b: &[u64]) -> Vec<u64> {
    let mut out: Vec<u64> = a.iter().chain(b).copied().collect();
    out.sort_unstable();
    out.dedup();
    if out.len() > MAX_PASSES_KEPT {
        out.drain(..out.len() - MAX_PASSES_KEPT);
    }
    out
}

impl ObjectRecord {
    /// Count `confidence` for `label` and make the leader the record's label (ties keep it).
    fn vote(&mut self, label: &str, confidence: f64) {
        *self.label_votes.entry(label.to_string()).or_insert(0.0) += confidence.max(0.0);
        let current = self.label_votes.get(&self.label).copied().unwrap_or(0.0);
        if let Some((leader, v)) = self
            .label_votes
            .iter()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map(|(l, v)| (l.clone(), *v))
            && v > current
        {
            self.label = leader;
        }
    }
}

impl ObjectRecord {
    pub fn measured(&self) -> bool {
        self.bbox.is_some()
    }
}

/// Normalised label for agreement: lower case, trimmed, a plural 's' removed.
pub fn normalise_label(label: &str) -> String {
    let l = label.trim().to_lowercase();
    let l = l.split_whitespace().collect::<Vec<_>>().join(" ");
    match l.strip_suffix('s') {
        Some(stem) if !stem.ends_with('s') && stem.len() > 2 => stem.to_string(),
        _ => l,
    }
}

/// When two labels agree: equal after [`normalise_label`], or the same class to the label matcher.
#[derive(Clone, Default)]
struct Agreement(Option<SharedMatcher>);

impl std::fmt::Debug for Agreement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0 {
            Some(m) => write!(f, "Agreement({})", m.name()),
            None => f.write_str("Agreement(normalised)"),
        }
    }
}

impl Agreement {
    fn agree(&self, a: &str, b: &str) -> bool {
        normalise_label(a) == normalise_label(b) || self.0.as_ref().is_some_and(|m| m.same(a, b))
    }
}

/// The graph.
#[derive(Debug, Clone)]
pub struct ObjectGraph {
    params: FusionParams,
    registry: Registry,
    records: BTreeMap<Handle, ObjectRecord>,
    agreement: Agreement,
    /// The next detector pass's number ([`Self::observe_pass`]).
    next_pass: u64,
}

impl ObjectGraph {
    pub fn new(params: FusionParams) -> Self {
        Self {
            params,
            registry: Registry::default(),
            records: BTreeMap::new(),
            agreement: Agreement::default(),
            next_pass: 0,
        }
    }

    /// Let labels agree through `matcher` as well as by normalised equality ("sofa" and "couch").
    pub fn set_matcher(&mut self, matcher: SharedMatcher) {
        self.agreement = Agreement(Some(matcher));
    }

    /// Whether two labels name the same class here.
    pub fn labels_agree(&self, a: &str, b: &str) -> bool {
        self.agreement.agree(a, b)
    }

    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// Mint a passage handle (passages live outside the graph but share the registry).
    pub fn mint_passage(&mut self) -> Handle {
        self.registry.mint(HandleKind::Passage)
    }

    /// Resolve object handle text to its live record.
    pub fn resolve(&self, text: &str) -> Result<&ObjectRecord, HandleError> {
        let h = self.registry.resolve_kind(text, HandleKind::Object)?;
        self.records
            .get(&h)
            .ok_or_else(|| HandleError::Stale(text.to_string()))
    }

    pub fn get(&self, h: Handle) -> Option<&ObjectRecord> {
        self.registry
            .resolve(h)
            .ok()
            .and_then(|h| self.records.get(&h))
    }

    /// Every live record, in handle order.
    pub fn records(&self) -> impl Iterator<Item = &ObjectRecord> {
        self.records.values()
    }

    pub fn len(&self) -> usize {
        self.records.len()
    }

    pub fn is_empty(&self) -> bool {
        self.records.is_empty()
    }

    /// The records a measured observation may belong to, best first: same label and overlapping
    /// or near (by IoU, then centroid distance), else the nearest record it is a part of
    /// ([`Self::part_of`]). Each comes with its rank key (tier, IoU, distance) for
    /// [`Self::observe_pass`]'s joint assignment.
    fn candidates(
        &self,
        label: &str,
        bbox: &OrientedBox,
        support: &[Vec3],
        max_size_m: Option<f64>,
        max_depth_m: Option<f64>,
    ) -> Vec<(Handle, Rank)> {
        let mut out: Vec<(Handle, Rank)> = self
            .records
            .values()
            .filter(|r| self.agreement.agree(&r.label, label))
            .filter_map(|r| {
                let b = r.bbox.as_ref()?;
                let iou = iou_3d(b, bbox);
                let d = (b.centre - bbox.centre).norm();
                let inside = b.contains(bbox.centre) || bbox.contains(b.centre);
                (iou >= self.params.min_iou || d <= self.params.max_centroid_m || inside)
                    .then_some((r, iou, d))
            })
            // After the overlap test: the fit check may refit the pooled points.
            .filter(|(r, _, _)| self.record_fits(r, support, bbox, max_size_m, max_depth_m))
            .map(|(r, iou, d)| (r.handle, Rank { tier: 0, iou, d }))
            .collect();
        out.sort_by(|a, b| a.1.order(&b.1));
        if out.is_empty()
            && let Some((h, d)) = self.part_of(label, bbox, support, max_size_m, max_depth_m)
        {
            out.push((
                h,
                Rank {
                    tier: 1,
                    iou: 0.0,
                    d,
                },
            ));
        }
        out
    }

    /// [`Self::fits_class`] for record `r` and an observation, with the observation's priors or
    /// else the record's.
    fn record_fits(
        &self,
        r: &ObjectRecord,
        support: &[Vec3],
        bbox: &OrientedBox,
        max_size_m: Option<f64>,
        max_depth_m: Option<f64>,
    ) -> bool {
        r.bbox.is_some_and(|rb| {
            self.fits_class(
                (&r.support, &rb),
                (support, bbox),
                max_size_m.or(r.max_size_m),
                max_depth_m.or(r.max_depth_m),
            )
        })
    }

    /// Whether supports `a` and `b` (with boxes `a_box`, `b_box`) pooled still fit the class: no
    /// longer than `max_size_m` and no deeper than `max_depth_m`, each plus `size_tolerance_m`, or
    /// than either part already is (classes without a prior always fit). The boxes' union decides
    /// when it fits; otherwise the trimmed fit of the points alone, since a completed box guesses
    /// at the unseen side.
    fn fits_class(
        &self,
        (a, a_box): (&[Vec3], &OrientedBox),
        (b, b_box): (&[Vec3], &OrientedBox),
        max_size_m: Option<f64>,
        max_depth_m: Option<f64>,
    ) -> bool {
        let tol = self.params.size_tolerance_m;
        let long = |f: &OrientedBox| f.size.x.max(f.size.y);
        let short = |f: &OrientedBox| f.size.x.min(f.size.y);
        // A part already past the prior (the lift admits up to its size slack: a shoe rack seen
        // as "shoe") shows the prior does not bind this object; the union may then be as large.
        let max_long = max_size_m.map(|m| (m + tol).max(long(a_box)).max(long(b_box)));
        let max_short = max_depth_m.map(|d| (d + tol).max(short(a_box)).max(short(b_box)));
        let fits = |f: &OrientedBox| {
            max_long.is_none_or(|m| long(f) <= m) && max_short.is_none_or(|d| short(f) <= d)
        };
        let corners: Vec<Vec3> = a_box
            .corners_xy()
            .iter()
            .chain(b_box.corners_xy().iter())
            .map(|c| Vec3::new(c.x, c.y, 0.0))
            .collect();
        if fits(&fit_box(&corners)) {
            return true;
        }
        let pool: Vec<Vec3> = a.iter().chain(b).copied().collect();
        pool.len() < 4
            || fits(&fit_box_trimmed(
                &pool,
                self.params.trim_fraction,
                self.params.min_trim_points,
            ))
    }

    /// The nearest record of the label that a new observation is a part of ([`Self::parts_of_one`]):
    /// a fragment (an armrest, one end of a sideboard) joins its object at once rather than waiting
    /// for the merge pass, which a tour's last frames never see.
    fn part_of(
        &self,
        label: &str,
        bbox: &OrientedBox,
        support: &[Vec3],
        max_size_m: Option<f64>,
        max_depth_m: Option<f64>,
    ) -> Option<(Handle, f64)> {
        self.records
            .values()
            .filter(|r| self.agreement.agree(&r.label, label))
            .filter_map(|r| {
                let b = r.bbox.as_ref()?;
                (self.parts_of_one(b, bbox, max_size_m.or(r.max_size_m))
                    && self.record_fits(r, support, bbox, max_size_m, max_depth_m))
                .then(|| (r.handle, (b.centre - bbox.centre).norm()))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
    }

    fn downsample(&self, points: &mut Vec<Vec3>) {
        let v = self.params.support_voxel_m;
        let mut seen = HashSet::new();
        // Keep the newest point of each voxel: iterate from the end, then restore order.
        points.reverse();
        points.retain(|p| {
            seen.insert((
                (p.x / v).floor() as i64,
                (p.y / v).floor() as i64,
                (p.z / v).floor() as i64,
            ))
        });
        points.reverse();
        if points.len() > self.params.max_support_points {
            let drop = points.len() - self.params.max_support_points;
            points.drain(..drop);
        }
    }

    /// The box of a support set, completed with what the views saw.
    fn fit(
        &self,
        support: &[Vec3],
        view: Option<&ViewExtent>,
        max_depth_m: Option<f64>,
    ) -> OrientedBox {
        let b = fit_box_trimmed(
            support,
            self.params.trim_fraction,
            self.params.min_trim_points,
        );
        match view {
            Some(v) => complete_box(
                &b,
                v,
                self.params.min_depth_m,
                max_depth_m.map_or(self.params.max_completed_depth_m, |d| {
                    d.min(self.params.max_completed_depth_m)
                }),
                self.params.floor_z_m,
            ),
            None => b,
        }
    }

    /// Record `h`'s support pooled with `extra` (downsampled), the views' union, and the box refitted
    /// to the pool (`None` when too few points support one).
    fn pooled(
        &self,
        h: Handle,
        extra: Vec<Vec3>,
        view: Option<ViewExtent>,
    ) -> (Vec<Vec3>, Option<ViewExtent>, Option<OrientedBox>) {
        let (mut pool, old_view, depth) = self
            .records
            .get(&h)
            .map(|r| (r.support.clone(), r.view, r.max_depth_m))
            .unwrap_or_default();
        pool.extend(extra);
        self.downsample(&mut pool);
        let view = union_view(old_view, view);
        let fitted = (pool.len() >= 4).then(|| self.fit(&pool, view.as_ref(), depth));
        (pool, view, fitted)
    }

    /// Fold in an observation; returns the handle of the record it updated or created. One
    /// observation is a pass of its own ([`Self::observe_pass`]).
    pub fn observe(&mut self, obs: Observation) -> Handle {
        let mut hs = self.observe_pass(vec![obs]);
        // One observation in, one handle out.
        hs.pop()
            .unwrap_or_else(|| self.registry.mint(HandleKind::Object))
    }

    /// Fold in the observations of one detector pass (one camera face's detections): returns, in
    /// order, the handle each updated or created. They are two objects each by definition (the
    /// detector reports an object once per face), so they are assigned jointly, at most one to a
    /// record, the best-ranked pairs first (IoU, then centroid distance); the rest mint records.
    /// Every record the pass touched remembers it, and records sharing a pass never merge.
    pub fn observe_pass(&mut self, observations: Vec<Observation>) -> Vec<Handle> {
        let pass = self.next_pass;
        self.next_pass += 1;
        let prepared: Vec<(Observation, Vec<Vec3>, Option<OrientedBox>)> = observations
            .into_iter()
            .map(|obs| {
                let mut support = obs.support.clone();
                self.downsample(&mut support);
                let bbox = (support.len() >= 4)
                    .then(|| self.fit(&support, obs.view.as_ref(), obs.max_depth_m));
                (obs, support, bbox)
            })
            .collect();
        let candidates: Vec<Vec<(Handle, Rank)>> = prepared
            .iter()
            .map(|(obs, support, bbox)| {
                bbox.as_ref().map_or_else(Vec::new, |b| {
                    self.candidates(&obs.label, b, support, obs.max_size_m, obs.max_depth_m)
                })
            })
            .collect();
        let mut pairs: Vec<(usize, Handle, Rank)> = candidates
            .iter()
            .enumerate()
            .flat_map(|(i, c)| c.iter().map(move |(h, rank)| (i, *h, *rank)))
            .collect();
        pairs.sort_by(|a, b| a.2.order(&b.2).then(a.0.cmp(&b.0)));
        let mut target: Vec<Option<Handle>> = vec![None; prepared.len()];
        let mut taken: HashSet<Handle> = HashSet::new();
        for (i, h, _) in pairs {
            if target[i].is_none() && !taken.contains(&h) {
                target[i] = Some(h);
                taken.insert(h);
            }
        }
        // A fragment (a leg, the top of a back) whose record another detection of the pass took
        // is no evidence of a second object: it joins that record as it would alone. So does a
        // detection whose box mostly overlaps the box of the detection that took the record.
        let winners: Vec<Option<Handle>> = target.clone();
        for (i, (_, _, bbox)) in prepared.iter().enumerate() {
            if target[i].is_some() {
                continue;
            }
            let (Some(b), Some((best, _))) = (bbox, candidates[i].first()) else {
                continue;
            };
            let record_volume = self
                .records
                .get(best)
                .and_then(|r| r.bbox)
                .map_or(0.0, |rb| rb.volume());
            let fragment = b.volume() < self.params.fragment_volume_fraction * record_volume;
            let duplicate = winners
                .iter()
                .position(|w| w.as_ref() == Some(best))
                .and_then(|j| prepared[j].2.as_ref())
                .is_some_and(|w| {
                    intersection_volume(b, w)
                        >= self.params.duplicate_overlap_fraction * b.volume().min(w.volume())
                });
            if fragment || duplicate {
                target[i] = Some(*best);
            }
        }
        prepared
            .into_iter()
            .zip(target)
            .map(|((obs, support, bbox), t)| match t {
                Some(h) => {
                    self.update(h, obs, support, pass);
                    h
                }
                None => self.mint(obs, support, bbox, pass),
            })
            .collect()
    }

    /// Pool an observation into record `h`.
    fn update(&mut self, h: Handle, obs: Observation, support: Vec<Vec3>, pass: u64) {
        let (merged, view, fitted) = self.pooled(h, support, obs.view);
        if let Some(r) = self.records.get_mut(&h) {
            r.view = view;
            r.support = merged;
            r.bbox = fitted.or(r.bbox);
            r.observations += 1;
            r.confidence = r.confidence.max(obs.confidence);
            r.last_seen_ns = r.last_seen_ns.max(obs.stamp_ns);
            r.first_seen_ns = r.first_seen_ns.min(obs.stamp_ns);
            r.provenance.insert(obs.provenance);
            r.vote(&obs.label, obs.confidence);
            if obs.bearing.is_some() {
                r.bearing = obs.bearing;
            }
            r.passes = union_passes(&r.passes, &[pass]);
        }
    }

    /// A new record for an observation that matched none.
    fn mint(
        &mut self,
        obs: Observation,
        support: Vec<Vec3>,
        bbox: Option<OrientedBox>,
        pass: u64,
    ) -> Handle {
        let handle = self.registry.mint(HandleKind::Object);
        let label_votes = BTreeMap::from([(obs.label.clone(), obs.confidence.max(0.0))]);
        self.records.insert(
            handle,
            ObjectRecord {
                handle,
                label_votes,
                label: obs.label,
                confidence: obs.confidence,
                bbox,
                bearing: obs.bearing,
                support,
                observations: 1,
                first_seen_ns: obs.stamp_ns,
                last_seen_ns: obs.stamp_ns,
                provenance: BTreeSet::from([obs.provenance]),
                view: obs.view,
                max_depth_m: obs.max_depth_m,
                max_size_m: obs.max_size_m,
                passes: vec![pass],
            },
        );
        handle
    }

    /// Merge `loser` into `survivor`: points pooled, box refitted, the loser's handle resolving to
    /// the survivor from now on.
    pub fn merge(&mut self, loser: Handle, survivor: Handle) -> Result<Handle, HandleError> {
        let (loser, survivor) = (
            self.registry.resolve(loser)?,
            self.registry.resolve(survivor)?,
        );
        if loser == survivor {
            return Ok(survivor);
        }
        let Some(l) = self.records.remove(&loser) else {
            return Err(HandleError::Stale(loser.to_string()));
        };
        self.registry.merge(loser, survivor)?;
        let (pooled, view, fitted) = self.pooled(survivor, l.support, l.view);
        if let Some(r) = self.records.get_mut(&survivor) {
            r.support = pooled;
            r.bbox = fitted.or(r.bbox);
            r.observations += l.observations;
            r.confidence = r.confidence.max(l.confidence);
            r.first_seen_ns = r.first_seen_ns.min(l.first_seen_ns);
            r.last_seen_ns = r.last_seen_ns.max(l.last_seen_ns);
            r.provenance.extend(l.provenance);
            r.view = view;
            r.passes = union_passes(&r.passes, &l.passes);
            for (label, v) in &l.label_votes {
                r.vote(label, *v);
            }
        }
        Ok(survivor)
    }
}

impl ObjectGraph {
    /// Join duplicates: measured records whose labels agree and whose boxes overlap by at least
    /// `min_iou` or contain each other's centres. The record with more observations survives (ties:
    /// the older handle); the loser's handle resolves to it. Returns the (loser, survivor) pairs.
    pub fn merge_pass(&mut self) -> Vec<(Handle, Handle)> {
        let mut merged = Vec::new();
        loop {
            let measured: Vec<(Handle, String, OrientedBox, u32, Option<f64>)> = self
                .records
                .values()
                .filter_map(|r| {
                    r.bbox
                        .map(|b| (r.handle, r.label.clone(), b, r.observations, r.max_size_m))
                })
                .collect();
            let mut pair = None;
            'outer: for (i, a) in measured.iter().enumerate() {
                for b in &measured[i + 1..] {
                    if !self.agreement.agree(&a.1, &b.1) || self.seen_apart(a.0, b.0) {
                        continue;
                    }
                    let overlap = iou_3d(&a.2, &b.2) >= self.params.min_iou
                        || a.2.contains(b.2.centre)
                        || b.2.contains(a.2.centre)
                        || self.parts_of_one(&a.2, &b.2, a.4.or(b.4));
                    if overlap && self.records_fit_class(a.0, b.0) {
                        pair = Some(if b.3 > a.3 { (a.0, b.0) } else { (b.0, a.0) });
                        break 'outer;
                    }
                }
            }
            let Some((loser, survivor)) = pair else {
                return merged;
            };
            if self.merge(loser, survivor).is_err() {
                return merged;
            }
            merged.push((loser, survivor));
        }
    }
}

impl ObjectGraph {
    /// Whether records `a` and `b` were two detections of one pass (so two objects).
    pub fn seen_apart(&self, a: Handle, b: Handle) -> bool {
        match (self.records.get(&a), self.records.get(&b)) {
            (Some(ra), Some(rb)) => share_a_pass(&ra.passes, &rb.passes),
            _ => false,
        }
    }

    /// [`Self::fits_class`] for two records, with either's priors.
    fn records_fit_class(&self, a: Handle, b: Handle) -> bool {
        match (self.records.get(&a), self.records.get(&b)) {
            (Some(ra), Some(rb)) => match (ra.bbox, rb.bbox) {
                (Some(ba), Some(bb)) => self.fits_class(
                    (&ra.support, &ba),
                    (&rb.support, &bb),
                    ra.max_size_m.or(rb.max_size_m),
                    ra.max_depth_m.or(rb.max_depth_m),
                ),
                _ => true,
            },
            _ => true,
        }
    }

    /// Whether two boxes of one label are parts of one object: footprints within
    /// `merge_gap_m`, heights overlapping by `merge_min_height_overlap`, and the box around both no larger than `max_size_m`.
    fn parts_of_one(&self, a: &OrientedBox, b: &OrientedBox, max_size_m: Option<f64>) -> bool {
        let Some(max_size_m) = max_size_m else {
            return false;
        };
        let overlap_m = a.z_max().min(b.z_max()) - a.z_min().max(b.z_min());
        let shorter_m = a.size.z.min(b.size.z);
        if overlap_m <= 0.0 || overlap_m < self.params.merge_min_height_overlap * shorter_m {
            return false;
        }
        if footprint_gap_m(a, b) > self.params.merge_gap_m {
            return false;
        }
        let corners: Vec<Vec3> = a
            .corners_xy()
            .iter()
            .chain(b.corners_xy().iter())
            .map(|c| Vec3::new(c.x, c.y, 0.0))
            .collect();
        let both = fit_box(&corners);
        both.size.x.max(both.size.y) <= max_size_m
    }
}

/// How well an observation matches a record: tier 0 overlaps or lies near it, tier 1 is a part
/// of it; within a tier, higher 3D IoU and then a nearer centroid rank first.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rank {
    tier: u8,
    iou: f64,
    d: f64,
}

impl Rank {
    /// Best first.
    fn order(&self, other: &Rank) -> std::cmp::Ordering {
        self.tier
            .cmp(&other.tier)
            .then(other.iou.total_cmp(&self.iou))
            .then(self.d.total_cmp(&other.d))
    }
}

/// The union of two views' vertical extents, keeping the newer viewer.
fn union_view(old: Option<ViewExtent>, new: Option<ViewExtent>) -> Option<ViewExtent> {
    match (old, new) {
        (Some(o), Some(n)) => Some(ViewExtent {
            viewer: n.viewer,
            z_min: o.z_min.min(n.z_min),
            z_max: o.z_max.max(n.z_max),
        }),
        (o, n) => n.or(o),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(x: f64, y: f64, s: f64) -> Vec<Vec3> {
        let mut v = Vec::new();
        for i in 0..=5 {
            for j in 0..=5 {
                for k in 0..=5 {
                    v.push(Vec3::new(
                        x + s * i as f64 / 5.0,
                        y + s * j as f64 / 5.0,
                        s * k as f64 / 5.0,
                    ));
                }
            }
        }
        v
    }

    #[test]
    fn same_object_updates_and_different_labels_or_places_mint() {
        let mut g = ObjectGraph::new(FusionParams::default());
        let a = g.observe(Observation::measured(
            "chair",
            0.9,
            cube(2.0, 0.0, 0.5),
            1,
            Provenance::Ground,
        ));
        assert_eq!(
            g.observe(Observation::measured(
                "Chairs",
                0.7,
                cube(2.1, 0.05, 0.5),
                2,
                Provenance::Detector
            )),
            a
        );
        let t = g.observe(Observation::measured(
            "table",
            0.9,
            cube(2.0, 0.0, 0.5),
            3,
            Provenance::Ground,
        ));
        assert_ne!(t, a);
        let far = g.observe(Observation::measured(
            "chair",
            0.9,
            cube(6.0, 0.0, 0.5),
            4,
            Provenance::Ground,
        ));
        assert_ne!(far, a);
        let r = g.get(a).expect("record");
        assert_eq!(r.observations, 2);
        assert_eq!(r.provenance.len(), 2);
        assert!(
            r.bbox.is_some_and(|b| b.size.x > 0.55),
            "extent grew with the shifted view"
        );
    }

    /// Points on a box's faces: `(x0, y0)` to `(x1, y1)` in plan, `z0` to `z1`, 5 cm apart.
    fn slab(x0: f64, x1: f64, y0: f64, y1: f64, z0: f64, z1: f64) -> Vec<Vec3> {
        let mut v = Vec::new();
        let steps = |a: f64, b: f64| ((b - a) / 0.05).round().max(1.0) as i32;
        let (nx, ny, nz) = (steps(x0, x1), steps(y0, y1), steps(z0, z1));
        for i in 0..=nx {
            for j in 0..=ny {
                for k in 0..=nz {
                    v.push(Vec3::new(
                        x0 + (x1 - x0) * i as f64 / nx as f64,
                        y0 + (y1 - y0) * j as f64 / ny as f64,
                        z0 + (z1 - z0) * k as f64 / nz as f64,
                    ));
                }
            }
        }
        v
    }

    fn desk(support: Vec<Vec3>) -> Observation {
        let mut o = Observation::measured("desk", 0.9, support, 1, Provenance::Detector);
        o.max_size_m = Some(2.0);
        o.max_depth_m = Some(0.9);
        o
    }

    #[test]
    fn desks_pushed_together_stay_apart_but_one_desk_seen_in_parts_joins() {
        let mut g = ObjectGraph::new(FusionParams::default());
        // Two desks 1.4 x 0.7 back to back: each a thin face seen from its own side; their boxes,
        // with the visible width's completion, overlap.
        let mut a = desk(slab(0.0, 0.05, 0.0, 1.4, 0.0, 0.75));
        a.view = Some(ViewExtent {
            viewer: crate::geometry::Vec2::new(-2.0, 0.7),
            z_min: 0.0,
            z_max: 0.75,
        });
        let mut b = desk(slab(1.35, 1.4, 0.0, 1.4, 0.0, 0.75));
        b.view = Some(ViewExtent {
            viewer: crate::geometry::Vec2::new(3.4, 0.7),
            z_min: 0.0,
            z_max: 0.75,
        });
        let ha = g.observe(a);
        let hb = g.observe(b);
        assert_ne!(ha, hb, "back to back: too deep for one desk");
        g.merge_pass();
        assert_eq!(g.len(), 2, "the merge pass keeps them apart");
        // End to end: two desks along y make 2.8 m, too long for one.
        let mut e = ObjectGraph::new(FusionParams::default());
        let hc = e.observe(desk(slab(0.0, 0.7, 1.4, 2.8, 0.0, 0.75)));
        let hd = e.observe(desk(slab(0.0, 0.7, 0.0, 1.4, 0.0, 0.75)));
        assert_ne!(hc, hd, "end to end: too long for one desk");
        e.merge_pass();
        assert_eq!(e.len(), 2);
        // One desk seen as two halves along its length joins.
        let mut h = ObjectGraph::new(FusionParams::default());
        let p = h.observe(desk(slab(5.0, 5.7, 0.0, 0.65, 0.0, 0.75)));
        let q = h.observe(desk(slab(5.0, 5.7, 0.7, 1.4, 0.0, 0.75)));
        assert_eq!(p, q, "two halves of one desk");
    }

    /// A chair's observation as the builder makes it: the class's plan length (0.7 m) as its
    /// size cap.
    fn chair(support: Vec<Vec3>) -> Observation {
        let mut o = Observation::measured("chair", 0.9, support, 1, Provenance::Detector);
        o.max_size_m = Some(0.7);
        o
    }

    /// Chairs 0.45 x 0.5 x 0.9 m along x, centres `apart_m` apart: each one's full support, and
    /// the sides facing each other (what a view into the gap between them returns), whose
    /// centroids lie within `max_centroid_m` of each other.
    fn chair_row(apart_m: f64) -> [Vec<Vec3>; 4] {
        [
            slab(-0.225, 0.225, -0.25, 0.25, 0.0, 0.9),
            slab(apart_m - 0.225, apart_m + 0.225, -0.25, 0.25, 0.0, 0.9),
            slab(0.1, 0.225, -0.25, 0.25, 0.0, 0.9),
            slab(apart_m - 0.225, apart_m - 0.1, -0.25, 0.25, 0.0, 0.9),
        ]
    }

    #[test]
    fn two_chairs_side_by_side_stay_two_records() {
        for apart_m in [0.5, 0.6, 0.7, 0.8] {
            let [a, b, a_side, b_side] = chair_row(apart_m);
            let mut g = ObjectGraph::new(FusionParams::default());
            // Seen together in one face: two detections, two objects, though each is only the
            // side facing the other and their centroids lie within the centroid radius.
            let hs = g.observe_pass(vec![chair(a_side.clone()), chair(b_side.clone())]);
            assert_eq!(hs.len(), 2);
            assert_ne!(hs[0], hs[1], "{apart_m} m apart, one pass: two records");
            // Then one at a time, from passes of their own, the facing sides among them.
            for support in [b_side.clone(), a.clone(), a_side, b.clone(), b_side, a, b] {
                g.observe(chair(support));
            }
            g.merge_pass();
            let boxes: Vec<OrientedBox> = g.records().filter_map(|r| r.bbox).collect();
            assert_eq!(boxes.len(), 2, "{apart_m} m apart: {boxes:?}");
            for b in &boxes {
                let long = b.size.x.max(b.size.y);
                assert!(long < 0.6, "{apart_m} m apart: a record spans {long:.2} m");
            }
        }
        // Seen only one at a time, the facing sides first (they join: 0.5 m of chair), the
        // second chair's whole support would make 1.15 m, more than one chair's plan (0.7 m
        // plus the tolerance): it stays a record of its own, and the merge pass keeps it apart.
        let [a, b, a_side, b_side] = chair_row(0.7);
        let mut g = ObjectGraph::new(FusionParams::default());
        for support in [a_side, b_side, a] {
            g.observe(chair(support));
        }
        let hb = g.observe(chair(b));
        g.merge_pass();
        assert_eq!(
            g.len(),
            2,
            "{:?}",
            g.records().map(|r| r.bbox).collect::<Vec<_>>()
        );
        assert!(g.get(hb).is_some_and(|r| r.observations == 1));
    }

    #[test]
    fn two_detections_of_one_pass_never_merge() {
        // Two boxes of one class with no size prior, 0.3 m apart and overlapping: alone, from
        // passes of their own, the second joins the first (the control).
        let a = slab(0.0, 0.4, 0.0, 0.4, 0.0, 0.4);
        let b = slab(0.3, 0.7, 0.0, 0.4, 0.0, 0.4);
        let item = |support: Vec<Vec3>| {
            Observation::measured("box", 0.9, support, 1, Provenance::Detector)
        };
        let mut apart = ObjectGraph::new(FusionParams::default());
        let ha = apart.observe(item(a.clone()));
        assert_eq!(
            apart.observe(item(b.clone())),
            ha,
            "the control: one pass each joins"
        );
        // Detected together in one face, they are two objects: two records ...
        let mut g = ObjectGraph::new(FusionParams::default());
        let hs = g.observe_pass(vec![item(a.clone()), item(b.clone())]);
        assert_eq!(hs.len(), 2);
        assert_ne!(hs[0], hs[1], "one pass: two records");
        assert!(g.seen_apart(hs[0], hs[1]));
        // ... which later single views update one each, the better-overlapping one ...
        assert_eq!(g.observe(item(a.clone())), hs[0]);
        assert_eq!(g.observe(item(b.clone())), hs[1]);
        // ... and which the merge pass never joins, though they overlap.
        assert!(g.merge_pass().is_empty());
        assert_eq!(g.len(), 2);
        // Seen together again, each detection goes to its own record, not both to one.
        let again = g.observe_pass(vec![item(b), item(a)]);
        assert_eq!(again, vec![hs[1], hs[0]]);
        assert_eq!(g.len(), 2);
        // The exception: a fragment of the pass (under `fragment_volume_fraction` of the volume
        // of the record it would join, which the other detection took) is part of that object.
        let leg = slab(0.0, 0.05, 0.0, 0.05, 0.0, 0.4);
        let with_leg = g.observe_pass(vec![item(slab(0.0, 0.4, 0.0, 0.4, 0.0, 0.4)), item(leg)]);
        assert_eq!(with_leg, vec![hs[0], hs[0]], "a leg joins its object");
        assert_eq!(g.len(), 2);
    }

    #[test]
    fn one_object_reported_twice_in_a_pass_is_one_record() {
        // A stool's record, then a pass with the stool again and a second, larger box of the same
        // class around it (a mask bled over a neighbour): the larger one holds all of the first,
        // so it is the same object reported twice and joins the record; no second stool.
        let stool = slab(0.0, 0.35, 0.0, 0.35, 0.0, 0.65);
        let item = |support: Vec<Vec3>| {
            Observation::measured("stool", 0.9, support, 1, Provenance::Detector)
        };
        let mut g = ObjectGraph::new(FusionParams::default());
        let h = g.observe(item(stool.clone()));
        let bled = slab(-0.1, 0.5, -0.1, 0.5, 0.1, 0.6);
        let hs = g.observe_pass(vec![item(stool), item(bled)]);
        assert_eq!(hs, vec![h, h], "one stool reported twice");
        assert_eq!(g.len(), 1);
        // The control: the same larger box beside the stool, not around it, is a second object.
        let beside = slab(0.25, 0.85, -0.1, 0.5, 0.1, 0.6);
        let mut g = ObjectGraph::new(FusionParams::default());
        let h = g.observe(item(slab(0.0, 0.35, 0.0, 0.35, 0.0, 0.65)));
        let hs = g.observe_pass(vec![
            item(slab(0.0, 0.35, 0.0, 0.35, 0.0, 0.65)),
            item(beside),
        ]);
        assert_eq!(hs[0], h);
        assert_ne!(hs[1], h, "side by side: two objects");
    }

    #[test]
    fn extent_beyond_the_class_prior_splits() {
        // Two 0.65 m-long parts overlapping by 0.2 m (IoU 0.18, centroids 0.45 m apart): one
        // 1.1 m object, or two chairs of at most 0.7 m each. The class's prior decides.
        let a = slab(0.0, 0.65, 0.0, 0.45, 0.0, 0.9);
        let b = slab(0.45, 1.1, 0.0, 0.45, 0.0, 0.9);
        let obs = |support: Vec<Vec3>, max_size_m: Option<f64>| {
            let mut o = Observation::measured("chair", 0.9, support, 1, Provenance::Detector);
            o.max_size_m = max_size_m;
            o
        };
        // No prior, or one the union fits (a sofa's 3.2 m): one record.
        for prior in [None, Some(3.2)] {
            let mut g = ObjectGraph::new(FusionParams::default());
            let ha = g.observe(obs(a.clone(), prior));
            assert_eq!(
                g.observe(obs(b.clone(), prior)),
                ha,
                "prior {prior:?}: joins"
            );
        }
        // A chair's plan (0.7 m; 1.1 m is past it plus the 0.3 m tolerance): two records, and
        // the merge pass keeps them apart.
        let mut g = ObjectGraph::new(FusionParams::default());
        let ha = g.observe(obs(a, Some(0.7)));
        let hb = g.observe(obs(b, Some(0.7)));
        assert_ne!(ha, hb, "beyond a chair's plan: two chairs");
        assert!(!g.seen_apart(ha, hb), "kept apart by extent alone");
        assert!(g.merge_pass().is_empty());
        for h in [ha, hb] {
            let long = g
                .get(h)
                .and_then(|r| r.bbox)
                .map(|b| b.size.x.max(b.size.y));
            assert!(long.is_some_and(|l| l < 0.7), "{long:?}");
        }
    }

    #[test]
    fn a_sofa_seen_from_both_ends_stays_one_record() {
        // A 2 m x 0.9 m sofa: from its west end the armrest and the front's west part, from its
        // east end the other armrest and the front's east part; passes of their own.
        let sofa = |support: Vec<Vec3>, viewer_x: f64| {
            let mut o = Observation::measured("sofa", 0.9, support, 1, Provenance::Detector);
            o.max_size_m = Some(3.2);
            o.view = Some(ViewExtent {
                viewer: crate::geometry::Vec2::new(viewer_x, -1.5),
                z_min: 0.0,
                z_max: 0.85,
            });
            o
        };
        let mut west = slab(0.0, 0.2, 0.0, 0.9, 0.0, 0.85);
        west.extend(slab(0.0, 1.2, 0.0, 0.05, 0.0, 0.45));
        let mut east = slab(1.8, 2.0, 0.0, 0.9, 0.0, 0.85);
        east.extend(slab(0.8, 2.0, 0.0, 0.05, 0.0, 0.45));
        let mut g = ObjectGraph::new(FusionParams::default());
        let w = g.observe(sofa(west.clone(), -1.0));
        let e = g.observe(sofa(east.clone(), 3.0));
        assert_eq!(w, e, "both ends of one sofa");
        g.merge_pass();
        assert_eq!(g.len(), 1);
        let b = g.get(w).and_then(|r| r.bbox).expect("measured");
        assert!(b.size.x.max(b.size.y) > 1.9, "the whole length: {b:?}");
        // Seen from each end in turn again, and in one face once (the detector reports it once).
        for (support, x) in [(west.clone(), -1.0), (east, 3.0), (west, -1.0)] {
            assert_eq!(g.observe_pass(vec![sofa(support, x)]), vec![w]);
        }
        assert_eq!(g.len(), 1);
    }

    #[test]
    fn an_object_standing_on_another_is_no_part_of_it() {
        let mut g = ObjectGraph::new(FusionParams::default());
        let obs = |z0: f64, z1: f64| {
            let mut o = Observation::measured(
                "tv",
                0.9,
                slab(0.0, 1.2, 0.0, 0.1, z0, z1),
                1,
                Provenance::Detector,
            );
            o.max_size_m = Some(2.0);
            o
        };
        let tv = g.observe(obs(0.55, 1.25));
        // A view reaching down onto the cabinet beneath (0 to 0.58 m) touches the TV's bottom.
        let below = g.observe(obs(0.0, 0.58));
        assert_ne!(tv, below);
        assert!(g.merge_pass().is_empty());
    }

    #[test]
    fn merged_handles_resolve_to_the_survivor() {
        let mut g = ObjectGraph::new(FusionParams::default());
        let a = g.observe(Observation::measured(
            "lamp",
            0.9,
            cube(0.0, 0.0, 0.3),
            1,
            Provenance::Detector,
        ));
        let b = g.observe(Observation::measured(
            "lamp",
            0.9,
            cube(3.0, 0.0, 0.3),
            1,
            Provenance::Detector,
        ));
        assert_eq!(g.merge(b, a), Ok(a));
        assert_eq!(g.resolve(&b.to_string()).map(|r| r.handle), Ok(a));
        assert_eq!(g.len(), 1);
        assert_eq!(
            g.resolve("obj_77").map(|r| r.handle).map_err(|e| e.code()),
            Err("unknown_handle")
        );
    }
}
