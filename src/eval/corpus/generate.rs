//! The question generator: per scene, challenge-style questions of the three kinds with truth
//! computed from the scene's geometry ([`super::relations`], [`super::reference_path`]), drawn
//! deterministically from one `ChaCha8Rng` seeded with the scene's seed. Candidates are always
//! enumerated in scene order and then shuffled by that generator, so the output never depends on a
//! hash map's order; the same scene, seed and parameters give byte-identical JSON.
//!
//! Only objects a robot can plausibly reach name anything: not structural classes
//! ([`STRUCTURAL_LABELS`]), and within the scoring tolerance of the traversable area the robot
//! reaches from the spawn, nor standing on an upper floor (`sim::levels::stands_on_upper_floor`);
//! destinations are also not overhead. Referents of object-reference and
//! counting questions are of a repeated class, so that without the relation the phrase is
//! ambiguous; every referring expression is then checked to name exactly its object.
//! An instruction whose reference path cannot be made is dropped and another drawn ([`Generated`]
//! counts them).
//!
//! `embodied-nav-mcp eval generate --out fixtures/corpus --seed 16` rewrites the committed corpus
//! (`docs/corpus.md`).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use anyhow::Context;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::reference_path::{
    NavGrid, PathParams, check_reference_path, densify, keep_outs, plan_reference_path,
};
use super::relations::{
    Expr, Phrase, Rel, RelationParams, SizeWord, colour_word, is_on, phrase_matches, resolve,
    size_word_holds,
};
use super::{BUILTIN_PREFIX, Constraint, CorpusScene, Question, QuestionKind, Truth};
use crate::geometry::{KeepOut, OrientedBox, Vec2, Vec3, footprint_gap_m, passage_segment};
use crate::sim::scene::{OVERHEAD_BOTTOM_MIN_M, Scene, StructureKind};

/// Labels never used as referents or anchors: the building, not its contents.
pub const STRUCTURAL_LABELS: &[&str] = &[
    "wall",
    "floor",
    "ceiling",
    "door",
    "door frame",
    "window",
    "light switch",
    "switch",
    "power outlet",
    "outlet",
    "socket",
    "ceiling light",
    "ceiling lamp",
    "column",
    "pillar",
    "stairs",
];

/// The generator's knobs (relations and paths have their own).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct GenerateParams {
    pub relations: RelationParams,
    pub paths: PathParams,
    /// Questions per scene of each kind. 2, 2, 1: the challenge's mix.
    pub instruction_following: usize,
    pub object_reference: usize,
    pub numerical: usize,
    /// "Take the path between A and B" / "avoid the path between": the footprint gap between A
    /// and B at least this (m; the robot needs twice the 0.34 m clearance). 0.9: ours.
    pub passage_min_m: f64,
    /// ... and at most this (m), so "between" means a gap. 2.5: ours.
    pub passage_max_m: f64,
    /// Candidate instructions tried per template before the next template (m). 40: ours.
    pub attempts_per_template: usize,
    /// Only objects in line of sight of the spawn (the smoke corpus). false.
    pub visible_only: bool,
    /// Height of the line of sight from the spawn (m). 0.75: about the challenge camera's.
    pub eye_height_m: f64,
    /// With `visible_only`, objects also within this of the spawn (m, centre). 6.0: ours.
    pub visible_max_m: f64,
}

impl Default for GenerateParams {
    fn default() -> Self {
        Self {
            relations: RelationParams::default(),
            paths: PathParams::default(),
            instruction_following: 2,
            object_reference: 2,
            numerical: 1,
            passage_min_m: 0.9,
            passage_max_m: 2.5,
            attempts_per_template: 40,
            visible_only: false,
            eye_height_m: 0.75,
            visible_max_m: 6.0,
        }
    }
}

/// Instruction-following templates (the `form` of their questions).
pub const INSTRUCTION_FORMS: &[&str] = &[
    "go_near_stop_farthest",
    "first_between_stop",
    "avoid_between",
    "path_near",
    "avoid_stop",
];
/// Object-reference templates.
pub const REFERENCE_FORMS: &[&str] = &[
    "find_closest",
    "find_farthest",
    "ref_between",
    "find_colour_on",
    "find_under",
    "find_above",
    "find_near",
    "find_with",
    "find_size",
];
/// Numerical templates.
pub const NUMERICAL_FORMS: &[&str] = &["count_on", "count_with", "count_near"];

/// What a generated question claims, in a form the corpus tests re-check against the scene.
#[derive(Debug, Clone, PartialEq)]
pub struct QuestionSpec {
    pub question: Question,
    /// Each referring expression of the question and the one object it must name.
    pub names: Vec<(Expr, u32)>,
    /// Numerical: the expression whose referents are counted.
    pub counted: Option<Expr>,
}

/// One scene's generated questions.
#[derive(Debug, Clone)]
pub struct Generated {
    pub corpus: CorpusScene,
    pub specs: Vec<QuestionSpec>,
    /// Instructions whose reference path could not be made (dropped, another drawn instead).
    pub dropped: usize,
}

/// The questions for one scene, as a corpus file's content.
pub fn generate_scene_questions(
    scene: &Scene,
    scene_ref: &str,
    seed: u64,
    params: &GenerateParams,
) -> CorpusScene {
    generate_scene(scene, scene_ref, seed, params).corpus
}

/// As [`generate_scene_questions`], with the claims and the drop count.
pub fn generate_scene(
    scene: &Scene,
    scene_ref: &str,
    seed: u64,
    params: &GenerateParams,
) -> Generated {
    let plan = [
        (
            QuestionKind::InstructionFollowing,
            params.instruction_following,
            INSTRUCTION_FORMS,
        ),
        (
            QuestionKind::ObjectReference,
            params.object_reference,
            REFERENCE_FORMS,
        ),
        (QuestionKind::Numerical, params.numerical, NUMERICAL_FORMS),
    ];
    generate_with(scene, scene_ref, seed, params, &plan)
}

/// The smoke corpus's three questions: one of each kind, over objects in sight of the spawn, in
/// the simplest forms.
pub fn generate_smoke(
    scene: &Scene,
    scene_ref: &str,
    seed: u64,
    params: &GenerateParams,
) -> Generated {
    let params = GenerateParams {
        visible_only: true,
        ..params.clone()
    };
    let plan: [(QuestionKind, usize, &[&str]); 3] = [
        (
            QuestionKind::InstructionFollowing,
            1,
            &["path_near", "avoid_stop"],
        ),
        (QuestionKind::ObjectReference, 1, &["find_closest"]),
        (QuestionKind::Numerical, 1, &["count_on", "count_near"]),
    ];
    generate_with(scene, scene_ref, seed, &params, &plan)
}

fn generate_with(
    scene: &Scene,
    scene_ref: &str,
    seed: u64,
    params: &GenerateParams,
    plan: &[(QuestionKind, usize, &[&str])],
) -> Generated {
    let mut ctx = Ctx::new(scene, params, seed);
    let mut specs = Vec::new();
    for &(_kind, count, forms) in plan {
        let mut order: Vec<&str> = forms.to_vec();
        order.shuffle(&mut ctx.rng);
        let mut made = 0;
        // Each template once in turn, then again from the start (another candidate), until done.
        for _round in 0..2 {
            for form in &order {
                if made >= count {
                    break;
                }
                if let Some((text, truth, names, counted)) = ctx.build(form) {
                    made += 1;
                    let n = specs.len() + 1;
                    ctx.texts.insert(text.clone());
                    specs.push(QuestionSpec {
                        question: Question {
                            id: format!("{}-{n}", scene.name),
                            text,
                            truth,
                            budget_s: None,
                            form: Some((*form).to_string()),
                        },
                        names,
                        counted,
                    });
                }
            }
        }
    }
    Generated {
        corpus: CorpusScene {
            scene: scene_ref.to_string(),
            source: "generated".into(),
            seed: Some(seed),
            questions: specs.iter().map(|s| s.question.clone()).collect(),
        },
        specs,
        dropped: ctx.dropped,
    }
}

type Built = (String, Truth, Vec<(Expr, u32)>, Option<Expr>);

/// Capitalise the first letter.
fn sentence(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().collect::<String>() + c.as_str(),
        None => String::new(),
    }
}

struct Ctx<'a> {
    scene: &'a Scene,
    p: &'a GenerateParams,
    grid: NavGrid,
    rng: ChaCha8Rng,
    /// Objects that may name anything, in scene order.
    eligible: Vec<u32>,
    /// ... and may be driven to.
    dests: BTreeSet<u32>,
    /// The object's shortest unique phrase (label, or colour and label), when it has one.
    unique: BTreeMap<u32, Phrase>,
    label_count: BTreeMap<String, usize>,
    texts: BTreeSet<String>,
    dropped: usize,
}

impl<'a> Ctx<'a> {
    fn new(scene: &'a Scene, p: &'a GenerateParams, seed: u64) -> Self {
        let grid = NavGrid::new(scene, &p.paths);
        let mut label_count = BTreeMap::new();
        for o in &scene.objects {
            *label_count.entry(o.label.clone()).or_insert(0) += 1;
        }
        let eligible: Vec<u32> = scene
            .objects
            .iter()
            .filter(|o| !STRUCTURAL_LABELS.contains(&o.label.to_lowercase().as_str()))
            .filter(|o| grid.closest_approach(&o.bbox()) <= p.paths.tolerance_m)
            // Upstairs is out of the ground-floor robot's reach and hidden by the slab from below
            // (issue #17): no question names it.
            .filter(|o| !crate::sim::levels::stands_on_upper_floor(scene, o))
            .filter(|o| {
                !p.visible_only
                    || (visible_from_spawn(scene, &o.bbox(), p.eye_height_m)
                        && o.bbox()
                            .centre
                            .xy()
                            .distance(Vec2::new(scene.spawn.x, scene.spawn.y))
                            <= p.visible_max_m)
            })
            .map(|o| o.id)
            .collect();
        let dests = eligible
            .iter()
            .copied()
            .filter(|&id| {
                scene
                    .object(id)
                    .is_some_and(|o| o.bbox().z_min() < OVERHEAD_BOTTOM_MIN_M)
            })
            .collect();
        let mut unique = BTreeMap::new();
        for o in &scene.objects {
            let bare = Phrase::label(&o.label);
            let coloured = Phrase::label(&o.label).with_colour(&colour_word(o));
            for ph in [bare, coloured] {
                if phrase_matches(scene, &ph, &p.relations) == [o.id] {
                    unique.insert(o.id, ph);
                    break;
                }
            }
        }
        Ctx {
            scene,
            p,
            grid,
            rng: ChaCha8Rng::seed_from_u64(seed),
            eligible,
            dests,
            unique,
            label_count,
            texts: BTreeSet::new(),
            dropped: 0,
        }
    }

    fn bbox(&self, id: u32) -> Option<OrientedBox> {
        self.scene.object(id).map(|o| o.bbox())
    }

    fn label(&self, id: u32) -> String {
        self.scene
            .object(id)
            .map(|o| o.label.clone())
            .unwrap_or_default()
    }

    fn repeated(&self, label: &str) -> bool {
        self.label_count.get(label).copied().unwrap_or(0) >= 2
    }

    /// Eligible objects with a unique phrase (anchors), in scene order.
    fn anchors(&self) -> Vec<u32> {
        self.eligible
            .iter()
            .copied()
            .filter(|id| self.unique.contains_key(id))
            .collect()
    }

    /// Labels of eligible objects, repeated ones only when asked, sorted.
    fn labels(&self, repeated_only: bool) -> Vec<String> {
        let set: BTreeSet<String> = self
            .eligible
            .iter()
            .map(|&id| self.label(id))
            .filter(|l| !repeated_only || self.repeated(l))
            .collect();
        set.into_iter().collect()
    }

    /// The expression resolves to exactly one eligible object.
    fn names_one(&self, e: &Expr) -> Option<u32> {
        match resolve(self.scene, e, &self.p.relations)?.as_slice() {
            [id] if self.eligible.contains(id) => Some(*id),
            _ => None,
        }
    }

    /// Referring expressions `<label> <rel> <anchor>` that name one eligible object of a repeated
    /// label, for one relation kind, in a deterministic order.
    fn relational(&self, kind: &str) -> Vec<(Expr, u32)> {
        let mut out = Vec::new();
        let labels = self.labels(true);
        let anchors = self.anchors();
        match kind {
            "between" => {
                for (n, &a) in anchors.iter().enumerate() {
                    for &b in &anchors[n + 1..] {
                        let (la, lb) = (self.label(a), self.label(b));
                        for l in labels.iter().filter(|l| **l != la && **l != lb) {
                            let e = Expr::with(
                                Phrase::label(l),
                                Rel::Between(self.unique[&a].clone(), self.unique[&b].clone()),
                            );
                            if let Some(t) = self.names_one(&e) {
                                out.push((e, t));
                            }
                        }
                    }
                }
            }
            "with" => {
                let ys = self.labels(false);
                for l in &labels {
                    for y in ys.iter().filter(|y| *y != l) {
                        let e = Expr::with(Phrase::label(l), Rel::With(Phrase::label(y)));
                        if let Some(t) = self.names_one(&e) {
                            out.push((e, t));
                        }
                    }
                }
            }
            "colour_on" => {
                for &a in &anchors {
                    let Some(ab) = self.bbox(a) else { continue };
                    for &t in &self.eligible {
                        let Some(o) = self.scene.object(t) else {
                            continue;
                        };
                        if t == a
                            || !self.repeated(&o.label)
                            || !is_on(&o.bbox(), &ab, &self.p.relations)
                        {
                            continue;
                        }
                        let e = Expr::with(
                            Phrase::label(&o.label).with_colour(&colour_word(o)),
                            Rel::On(self.unique[&a].clone()),
                        );
                        if self.names_one(&e) == Some(t) {
                            out.push((e, t));
                        }
                    }
                }
            }
            "size" => {
                for &t in &self.eligible {
                    let Some(o) = self.scene.object(t) else {
                        continue;
                    };
                    for w in [SizeWord::Large, SizeWord::Small] {
                        if size_word_holds(self.scene, o, w, self.p.relations.size_ratio) {
                            let e = Expr::plain(Phrase::label(&o.label).with_size(w));
                            if self.names_one(&e) == Some(t) {
                                out.push((e, t));
                            }
                        }
                    }
                }
            }
            _ => {
                for &a in &anchors {
                    let ph = self.unique[&a].clone();
                    let rel = match kind {
                        "closest" => Rel::Closest(ph),
                        "farthest" => Rel::Farthest(ph),
                        "on" => Rel::On(ph),
                        "under" => Rel::Under(ph),
                        "above" => Rel::Above(ph),
                        "near" => Rel::Near(ph),
                        _ => return out,
                    };
                    for l in labels.iter().filter(|l| **l != self.label(a)) {
                        let e = Expr::with(Phrase::label(l), rel.clone());
                        if let Some(t) = self.names_one(&e) {
                            out.push((e, t));
                        }
                    }
                }
            }
        }
        out
    }

    fn shuffled<T>(&mut self, mut v: Vec<T>) -> Vec<T> {
        v.shuffle(&mut self.rng);
        v
    }

    /// Pairs with a real passage between them (gap in range, nothing else in it), both anchors.
    fn passages(&self) -> Vec<(u32, u32)> {
        let anchors: Vec<u32> = self
            .anchors()
            .into_iter()
            .filter(|&id| self.scene.object(id).is_some_and(|o| o.is_obstacle()))
            .collect();
        let others: Vec<(Option<u32>, OrientedBox)> = self
            .scene
            .objects
            .iter()
            .filter(|o| o.is_obstacle())
            .map(|o| (Some(o.id), o.bbox()))
            .chain(
                self.scene
                    .structures
                    .iter()
                    .filter(|s| s.is_obstacle())
                    .map(|s| (None, s.bbox())),
            )
            .collect();
        let mut out = Vec::new();
        for (n, &a) in anchors.iter().enumerate() {
            for &b in &anchors[n + 1..] {
                let (Some(ab), Some(bb)) = (self.bbox(a), self.bbox(b)) else {
                    continue;
                };
                let gap = footprint_gap_m(&ab, &bb);
                if gap < self.p.passage_min_m || gap > self.p.passage_max_m {
                    continue;
                }
                let seg = passage_segment(&ab, &bb).segment;
                let blocked = (1..20).any(|k| {
                    let t = f64::from(k) / 20.0;
                    let q = seg.a + (seg.b - seg.a) * t;
                    others
                        .iter()
                        .any(|(id, bx)| *id != Some(a) && *id != Some(b) && bx.contains_xy(q))
                });
                if !blocked {
                    out.push((a, b));
                }
            }
        }
        out
    }

    fn phrase(&self, id: u32) -> Option<Phrase> {
        self.unique.get(&id).cloned()
    }

    /// Destinations with a unique phrase, in scene order.
    fn simple_dests(&self) -> Vec<u32> {
        self.anchors()
            .into_iter()
            .filter(|id| self.dests.contains(id))
            .collect()
    }

    /// The reference path, or a drop.
    fn path(&mut self, constraints: &[Constraint]) -> Option<Vec<[f64; 2]>> {
        let made = plan_reference_path(self.scene, &self.grid, constraints, &self.p.paths)
            .ok()
            .filter(|path| {
                check_reference_path(self.scene, constraints, path, &self.p.paths).is_ok()
            });
        if made.is_none() {
            self.dropped += 1;
        }
        made
    }

    fn instruction(
        &mut self,
        text: String,
        constraints: Vec<Constraint>,
        names: Vec<(Expr, u32)>,
    ) -> Option<Built> {
        if self.texts.contains(&text) {
            return None;
        }
        let reference_path = self.path(&constraints)?;
        Some((
            text,
            Truth::InstructionFollowing {
                constraints,
                reference_path,
            },
            names,
            None,
        ))
    }

    /// Whether the unconstrained path to `dest` enters the keep-out (so avoiding it matters).
    fn free_path_enters(&self, dest: u32, keep_out: &Constraint) -> bool {
        let c = [Constraint::GoTo { object: dest }];
        let Ok(path) = plan_reference_path(self.scene, &self.grid, &c, &self.p.paths) else {
            return false;
        };
        let zones: Vec<KeepOut> =
            keep_outs(self.scene, std::slice::from_ref(keep_out), &self.p.paths);
        densify(&path, 0.05)
            .iter()
            .any(|p| zones.iter().any(|z| z.contains(*p)))
    }

    fn build(&mut self, form: &str) -> Option<Built> {
        let attempts = self.p.attempts_per_template;
        let plain = |ph: &Phrase, id: u32| (Expr::plain(ph.clone()), id);
        match form {
            "go_near_stop_farthest" => {
                let mut xs = Vec::new();
                for kind in ["under", "on", "with", "near", "closest"] {
                    xs = self
                        .relational(kind)
                        .into_iter()
                        .filter(|(_, t)| self.dests.contains(t))
                        .collect();
                    if !xs.is_empty() {
                        break;
                    }
                }
                let zs: Vec<(Expr, u32)> = self
                    .relational("farthest")
                    .into_iter()
                    .filter(|(_, t)| self.dests.contains(t))
                    .collect();
                let xs = self.shuffled(xs);
                let zs = self.shuffled(zs);
                let mut tried = 0;
                for (x, xid) in &xs {
                    for (z, zid) in &zs {
                        if xid == zid || tried >= attempts {
                            continue;
                        }
                        tried += 1;
                        let text =
                            format!("Go near the {} and stop at the {}.", x.text(), z.text());
                        let c = vec![
                            Constraint::GoNear { object: *xid },
                            Constraint::StopAt { object: *zid },
                        ];
                        if let Some(b) =
                            self.instruction(text, c, vec![(x.clone(), *xid), (z.clone(), *zid)])
                        {
                            return Some(b);
                        }
                    }
                }
                None
            }
            "first_between_stop" | "avoid_between" => {
                let pairs = self.shuffled(self.passages());
                let dests = self.shuffled(self.simple_dests());
                let mut tried = 0;
                if form == "first_between_stop" {
                    for &(a, b) in &pairs {
                        for &x in &dests {
                            for &c in &dests {
                                if x == c
                                    || [a, b].contains(&x)
                                    || [a, b].contains(&c)
                                    || tried >= attempts
                                {
                                    continue;
                                }
                                tried += 1;
                                let (pa, pb, px, pc) = (
                                    self.phrase(a)?,
                                    self.phrase(b)?,
                                    self.phrase(x)?,
                                    self.phrase(c)?,
                                );
                                let text = format!(
                                    "First, go to the {}, then take the path between the {} and the {}, and stop at the {}.",
                                    px.text(),
                                    pa.text(),
                                    pb.text(),
                                    pc.text()
                                );
                                let cs = vec![
                                    Constraint::GoTo { object: x },
                                    Constraint::PassBetween { a, b },
                                    Constraint::StopAt { object: c },
                                ];
                                let names = vec![
                                    plain(&px, x),
                                    plain(&pa, a),
                                    plain(&pb, b),
                                    plain(&pc, c),
                                ];
                                if let Some(r) = self.instruction(text, cs, names) {
                                    return Some(r);
                                }
                            }
                        }
                    }
                    return None;
                }
                // Keep-outs the direct path would enter first.
                let mut combos: Vec<(bool, u32, u32, u32)> = Vec::new();
                for &(a, b) in &pairs {
                    for &x in &dests {
                        if ![a, b].contains(&x) {
                            let k = Constraint::AvoidBetween { a, b };
                            combos.push((!self.free_path_enters(x, &k), a, b, x));
                        }
                        if combos.len() > 4 * attempts {
                            break;
                        }
                    }
                }
                combos.sort_by_key(|t| t.0);
                for &(_, a, b, x) in combos.iter().take(attempts) {
                    let (pa, pb, px) = (self.phrase(a)?, self.phrase(b)?, self.phrase(x)?);
                    let text = format!(
                        "Go to the {}, avoiding the path between the {} and the {}.",
                        px.text(),
                        pa.text(),
                        pb.text()
                    );
                    let cs = vec![
                        Constraint::GoTo { object: x },
                        Constraint::AvoidBetween { a, b },
                    ];
                    let names = vec![plain(&px, x), plain(&pa, a), plain(&pb, b)];
                    if let Some(r) = self.instruction(text, cs, names) {
                        return Some(r);
                    }
                }
                None
            }
            "path_near" => {
                let dests = self.shuffled(self.simple_dests());
                let nears = self.shuffled(self.simple_dests());
                let mut tried = 0;
                for &x in &nears {
                    for &y in &dests {
                        if x == y || tried >= attempts {
                            continue;
                        }
                        tried += 1;
                        let (px, py) = (self.phrase(x)?, self.phrase(y)?);
                        let text =
                            format!("Take the path near the {} to the {}.", px.text(), py.text());
                        let cs = vec![
                            Constraint::PassNear { object: x },
                            Constraint::GoTo { object: y },
                        ];
                        if let Some(r) =
                            self.instruction(text, cs, vec![plain(&px, x), plain(&py, y)])
                        {
                            return Some(r);
                        }
                    }
                }
                None
            }
            "avoid_stop" => {
                let dests = self.shuffled(self.simple_dests());
                let mut combos: Vec<(bool, u32, u32)> = Vec::new();
                for &y in &dests {
                    for &x in &dests {
                        // A destination near the object to avoid contradicts the instruction
                        // ("avoid the TV and stop at the TV cabinet" with the TV on it): its
                        // footprint must lie outside the keep-out.
                        let apart = match (self.bbox(x), self.bbox(y)) {
                            (Some(a), Some(b)) => {
                                footprint_gap_m(&a, &b) > self.p.paths.near_margin_m
                            }
                            _ => false,
                        };
                        if x != y && apart {
                            let k = Constraint::AvoidNear { object: x };
                            combos.push((!self.free_path_enters(y, &k), x, y));
                        }
                    }
                    if combos.len() > 4 * attempts {
                        break;
                    }
                }
                combos.sort_by_key(|t| t.0);
                for &(_, x, y) in combos.iter().take(attempts) {
                    let (px, py) = (self.phrase(x)?, self.phrase(y)?);
                    let text = format!("Avoid the {} and stop at the {}.", px.text(), py.text());
                    let cs = vec![
                        Constraint::AvoidNear { object: x },
                        Constraint::StopAt { object: y },
                    ];
                    if let Some(r) = self.instruction(text, cs, vec![plain(&px, x), plain(&py, y)])
                    {
                        return Some(r);
                    }
                }
                None
            }
            "find_closest" | "find_farthest" | "ref_between" | "find_colour_on" | "find_under"
            | "find_above" | "find_near" | "find_with" | "find_size" => {
                let kind = match form {
                    "find_closest" => "closest",
                    "find_farthest" => "farthest",
                    "ref_between" => "between",
                    "find_colour_on" => "colour_on",
                    "find_under" => "under",
                    "find_above" => "above",
                    "find_near" => "near",
                    "find_with" => "with",
                    _ => "size",
                };
                let cands = self.relational(kind);
                let cands = self.shuffled(cands);
                for (e, t) in cands {
                    let text = if form == "ref_between" {
                        format!("{}.", sentence(&format!("the {}", e.text())))
                    } else {
                        format!("Find the {}.", e.text())
                    };
                    if self.texts.contains(&text) {
                        continue;
                    }
                    return Some((
                        text,
                        Truth::ObjectReference { target: t },
                        vec![(e, t)],
                        None,
                    ));
                }
                None
            }
            "count_on" | "count_with" | "count_near" => {
                let labels = self.labels(true);
                let mut cands: Vec<((bool, bool), Expr, Vec<u32>)> = Vec::new();
                let anchors = self.anchors();
                let rel_anchors: Vec<Rel> = match form {
                    "count_on" => anchors
                        .iter()
                        .map(|a| Rel::On(self.unique[a].clone()))
                        .collect(),
                    "count_near" => anchors
                        .iter()
                        .map(|a| Rel::Near(self.unique[a].clone()))
                        .collect(),
                    _ => self
                        .labels(false)
                        .iter()
                        .map(|y| Rel::With(Phrase::label(y)))
                        .collect(),
                };
                for rel in rel_anchors {
                    let anchor_label = match &rel {
                        Rel::On(a) | Rel::Near(a) | Rel::With(a) => a.label.clone(),
                        _ => String::new(),
                    };
                    for l in labels.iter().filter(|l| **l != anchor_label) {
                        let e = Expr::with(Phrase::label(l), rel.clone());
                        let Some(ids) = resolve(self.scene, &e, &self.p.relations) else {
                            continue;
                        };
                        if ids.is_empty() || !ids.iter().all(|id| self.eligible.contains(id)) {
                            continue;
                        }
                        let all = self.label_count.get(l).copied().unwrap_or(0);
                        // Prefer counts of two or more that the relation decides (not every
                        // object of the class).
                        cands.push(((ids.len() < 2, ids.len() == all), e, ids));
                    }
                }
                let mut cands = self.shuffled(cands);
                cands.sort_by_key(|c| c.0);
                for (_, e, ids) in cands {
                    let text = match (&e.rel, form) {
                        (Some(Rel::On(a)), _) => {
                            format!("How many {} are on the {}?", e.head.plural_text(), a.text())
                        }
                        (Some(Rel::Near(a)), _) => {
                            format!(
                                "How many {} are near the {}?",
                                e.head.plural_text(),
                                a.text()
                            )
                        }
                        (Some(Rel::With(y)), _) => format!(
                            "Count the number of {} with {} on them.",
                            e.head.plural_text(),
                            y.plural_text()
                        ),
                        _ => continue,
                    };
                    if self.texts.contains(&text) {
                        continue;
                    }
                    let truth = Truth::Numerical {
                        count: ids.len() as u32,
                        counted: ids,
                    };
                    return Some((text, truth, vec![], Some(e)));
                }
                None
            }
            _ => None,
        }
    }
}

/// Whether nothing structural (walls, doors, jambs, lintels) stands between the spawn's eye and
/// the box's centre.
pub fn visible_from_spawn(scene: &Scene, b: &OrientedBox, eye_height_m: f64) -> bool {
    let eye = Vec3::new(scene.spawn.x, scene.spawn.y, eye_height_m);
    let to = b.centre - eye;
    let dist = to.norm();
    if dist <= 1e-9 {
        return true;
    }
    let dir = to * (1.0 / dist);
    !scene
        .structures
        .iter()
        .filter(|s| {
            matches!(
                s.kind,
                StructureKind::Wall
                    | StructureKind::Door
                    | StructureKind::Jamb
                    | StructureKind::Lintel
            )
        })
        .any(|s| {
            s.bbox()
                .ray_hit(eye, dir)
                .is_some_and(|t| t > 1e-6 && t < dist - 1e-6)
        })
}

/// `eval generate`: write a corpus folder.
#[derive(clap::Args, Debug, Clone)]
pub struct GenerateArgs {
    /// The corpus folder to write (one `<scene>.json` per scene; scene files under `scenes/`).
    #[arg(long)]
    pub out: PathBuf,
    /// Base seed; each scene's seed is derived from it and the scene's name.
    #[arg(long, default_value_t = DEFAULT_SEED)]
    pub seed: u64,
    /// Scenes, comma-separated: `builtin:NAME`, `procedural:KIND:SEED` (`sim generate`), or a
    /// scene JSON / challenge `object_list.txt` path (relative to the current directory, else to
    /// `--out`). Default: the committed corpus's list ([`DEFAULT_SCENES`]).
    #[arg(long, value_delimiter = ',')]
    pub scenes: Vec<String>,
    /// The 3-question smoke corpus (one question per kind on `builtin:flat` unless `--scenes`).
    #[arg(long)]
    pub smoke: bool,
}

/// The committed corpus's base seed.
pub const DEFAULT_SEED: u64 = 16;

/// The committed corpus's scenes: the eight fixtures (two_level, issue #17's two-level home,
/// among them), eight procedural scenes and the imported
/// sample object list (its scene JSON committed under `fixtures/corpus/scenes/`).
pub const DEFAULT_SCENES: &[&str] = &[
    "builtin:apartment",
    "builtin:flat",
    "builtin:hotel_room",
    "builtin:living_room",
    "builtin:living_room_2",
    "builtin:office",
    "builtin:studio",
    "builtin:two_level",
    "procedural:apartment:1",
    "procedural:apartment:2",
    "procedural:living_room:3",
    "procedural:studio:4",
    "procedural:office:5",
    "procedural:office:6",
    "procedural:hotel_room:7",
    "procedural:living_room:8",
    "scenes/flat_object_list.json",
];

/// A scene's own seed from the base seed and its name (FNV-1a of the name, mixed by splitmix64).
pub fn scene_seed(base: u64, name: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in name.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    let mut z = (base ^ h).wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A scene named by a `--scenes` entry, and the scene file's text to write under `scenes/` (none
/// for a built-in). A scene JSON is copied byte for byte (a float does not always survive a parse
/// and a print unchanged); an imported list or a procedural scene is printed canonically.
fn load_spec(spec: &str, out: &Path) -> anyhow::Result<(Scene, Option<String>)> {
    use crate::sim::scene_io::{load_scene, parse_scene_json, scene_to_json};
    if let Some(name) = spec.strip_prefix(BUILTIN_PREFIX) {
        let b = crate::sim::builtin::BuiltinScene::named(name)
            .with_context(|| format!("no built-in scene is called {name:?}"))?;
        return Ok((b.scene()?, None));
    }
    let text = if let Some(rest) = spec.strip_prefix("procedural:") {
        let (kind, seed) = rest
            .split_once(':')
            .with_context(|| format!("{spec:?}: want procedural:KIND:SEED"))?;
        let kind = <crate::sim::generate::SceneKind as clap::ValueEnum>::from_str(kind, true)
            .map_err(|e| anyhow::anyhow!("{spec:?}: {e}"))?;
        let seed: u64 = seed
            .parse()
            .with_context(|| format!("{spec:?}: bad seed"))?;
        scene_to_json(&crate::sim::generate::generate(kind, seed))
    } else {
        let here = PathBuf::from(spec);
        let path = if here.exists() { here } else { out.join(spec) };
        let is_json = path
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("json"));
        if is_json {
            std::fs::read_to_string(&path)
                .with_context(|| format!("{}: cannot read", path.display()))?
        } else {
            scene_to_json(&load_scene(&path)?)
        }
    };
    // Questions come from the scene as the written file gives it, so regenerating from that file
    // gives the same questions.
    Ok((parse_scene_json(&text, spec)?, Some(text)))
}

/// The canonical text of a corpus file: pretty JSON (field order as declared) and a newline.
pub fn corpus_to_json(c: &CorpusScene) -> anyhow::Result<String> {
    Ok(serde_json::to_string_pretty(c)? + "\n")
}

/// `embodied-nav-mcp eval generate`.
pub fn run(args: &GenerateArgs) -> anyhow::Result<()> {
    let specs: Vec<String> = if !args.scenes.is_empty() {
        args.scenes.clone()
    } else if args.smoke {
        vec!["builtin:flat".into()]
    } else {
        DEFAULT_SCENES.iter().map(|s| (*s).to_string()).collect()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("{}: cannot create", args.out.display()))?;
    let params = GenerateParams::default();
    let mut names = BTreeSet::new();
    for spec in &specs {
        let (scene, text) = load_spec(spec, &args.out)?;
        if !names.insert(scene.name.clone()) {
            anyhow::bail!("two scenes are called {:?}", scene.name);
        }
        let scene_ref = match text {
            Some(text) => {
                let dir = args.out.join("scenes");
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("{}: cannot create", dir.display()))?;
                let file = dir.join(format!("{}.json", scene.name));
                std::fs::write(&file, text)
                    .with_context(|| format!("{}: cannot write", file.display()))?;
                format!("scenes/{}.json", scene.name)
            }
            None => spec.clone(),
        };
        let seed = scene_seed(args.seed, &scene.name);
        let g = if args.smoke {
            generate_smoke(&scene, &scene_ref, seed, &params)
        } else {
            generate_scene(&scene, &scene_ref, seed, &params)
        };
        let file = args.out.join(format!("{}.json", scene.name));
        std::fs::write(&file, corpus_to_json(&g.corpus)?)
            .with_context(|| format!("{}: cannot write", file.display()))?;
        eprintln!(
            "{}: {} questions, {} instructions dropped (no reference path)",
            file.display(),
            g.corpus.questions.len(),
            g.dropped
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::{Rgb, SceneObject, Spawn, Structure};

    fn obj(id: u32, label: &str, c: [f64; 3], s: [f64; 3], rgb: Rgb) -> SceneObject {
        SceneObject {
            id,
            label: label.into(),
            centre: c,
            size: s,
            heading_rad: 0.0,
            colour: rgb,
            colour_name: None,
            attributes: Default::default(),
        }
    }

    /// A 10 m x 8 m floor: two tables (a cup on the first, two books on the second), three chairs,
    /// a sofa and a shelf, a plant and a lamp.
    fn room() -> Scene {
        let (red, blue, green) = (Rgb(200, 30, 30), Rgb(40, 80, 200), Rgb(40, 150, 60));
        Scene {
            name: "room".into(),
            description: None,
            spawn: Spawn::default(),
            objects: vec![
                obj(1, "table", [2.0, 2.0, 0.4], [1.2, 0.8, 0.8], red),
                obj(2, "table", [2.0, -2.0, 0.4], [1.2, 0.8, 0.8], blue),
                obj(3, "cup", [2.1, 2.0, 0.85], [0.1, 0.1, 0.1], blue),
                obj(4, "book", [1.8, -2.0, 0.82], [0.2, 0.3, 0.04], red),
                obj(5, "book", [2.2, -2.0, 0.82], [0.2, 0.3, 0.04], green),
                obj(6, "chair", [3.2, 2.0, 0.45], [0.5, 0.5, 0.9], red),
                obj(7, "chair", [3.2, -2.0, 0.45], [0.5, 0.5, 0.9], blue),
                obj(8, "chair", [-2.0, 3.0, 0.45], [0.5, 0.5, 0.9], green),
                obj(9, "sofa", [-3.0, -2.5, 0.4], [2.0, 0.9, 0.8], green),
                obj(10, "shelf", [-3.0, 0.0, 0.9], [0.4, 1.2, 1.8], red),
                obj(11, "plant", [4.0, 0.0, 0.4], [0.4, 0.4, 0.8], green),
                obj(12, "window", [0.0, 3.95, 1.5], [1.0, 0.1, 1.0], blue),
            ],
            structures: vec![Structure {
                kind: StructureKind::Floor,
                centre: [0.0, 0.0, -0.05],
                size: [10.0, 8.0, 0.1],
                heading_rad: 0.0,
                synthesised: false,
            }],
            traversable: None,
        }
    }

    #[test]
    fn five_questions_that_check_and_repeat() {
        let s = room();
        let p = GenerateParams::default();
        let g = generate_scene(&s, "scenes/room.json", 7, &p);
        let kinds: Vec<QuestionKind> = g.corpus.questions.iter().map(|q| q.truth.kind()).collect();
        assert_eq!(
            kinds,
            vec![
                QuestionKind::InstructionFollowing,
                QuestionKind::InstructionFollowing,
                QuestionKind::ObjectReference,
                QuestionKind::ObjectReference,
                QuestionKind::Numerical
            ],
            "{:#?}",
            g.corpus
        );
        for spec in &g.specs {
            for (e, id) in &spec.names {
                assert_eq!(
                    resolve(&s, e, &p.relations),
                    Some(vec![*id]),
                    "{}",
                    e.text()
                );
                assert!(*id != 12, "the window is structural");
            }
            if let Truth::InstructionFollowing {
                constraints,
                reference_path,
            } = &spec.question.truth
            {
                check_reference_path(&s, constraints, reference_path, &p.paths).unwrap();
            }
        }
        let again = generate_scene(&s, "scenes/room.json", 7, &p);
        assert_eq!(g.corpus, again.corpus);
        assert_eq!(g.corpus.questions[0].id, "room-1");
        assert_eq!(g.corpus.questions[4].id, "room-5");
    }

    #[test]
    fn counting_on_a_table() {
        // Books: two, both on the blue table; the relation "on the blue table" counts both, and
        // "Count the number of tables with books on them" counts the blue one.
        let s = room();
        let p = GenerateParams::default();
        let mut ctx = Ctx::new(&s, &p, 1);
        let (text, truth, _, e) = ctx.build("count_with").unwrap();
        let e = e.unwrap();
        let ids = resolve(&s, &e, &RelationParams::default()).unwrap();
        match truth {
            Truth::Numerical { count, counted } => {
                assert_eq!(count as usize, counted.len());
                assert_eq!(counted, ids);
            }
            t => panic!("{t:?}"),
        }
        assert!(text.starts_with("Count the number of "), "{text}");
        let on = Expr::with(
            Phrase::label("book"),
            Rel::On(Phrase::label("table").with_colour("blue")),
        );
        assert_eq!(
            resolve(&s, &on, &RelationParams::default()),
            Some(vec![4, 5])
        );
        let with = Expr::with(Phrase::label("table"), Rel::With(Phrase::label("book")));
        assert_eq!(
            resolve(&s, &with, &RelationParams::default()),
            Some(vec![2])
        );
    }

    #[test]
    fn phrasings() {
        let s = room();
        let p = GenerateParams::default();
        let mut ctx = Ctx::new(&s, &p, 3);
        let (t, ..) = ctx.build("ref_between").unwrap();
        assert!(
            t.starts_with("The ") && t.contains(" between the ") && t.ends_with('.'),
            "{t}"
        );
        let (t, truth, ..) = ctx.build("first_between_stop").unwrap();
        assert!(
            t.starts_with("First, go to the ") && t.contains(", then take the path between the "),
            "{t}"
        );
        match truth {
            Truth::InstructionFollowing { constraints, .. } => {
                assert!(matches!(constraints[1], Constraint::PassBetween { .. }));
            }
            t => panic!("{t:?}"),
        }
        let (t, ..) = ctx.build("avoid_stop").unwrap();
        assert!(
            t.starts_with("Avoid the ") && t.contains(" and stop at the "),
            "{t}"
        );
        let (t, ..) = ctx.build("find_colour_on").unwrap();
        assert!(
            t == "Find the red book on the blue table."
                || t == "Find the green book on the blue table.",
            "{t}"
        );
        let (t, truth, ..) = ctx.build("find_farthest").unwrap();
        assert!(t.contains(" farthest from the "), "{t}");
        assert!(matches!(truth, Truth::ObjectReference { .. }));
    }

    #[test]
    fn scene_seeds_differ_by_name() {
        assert_ne!(scene_seed(16, "flat"), scene_seed(16, "office"));
        assert_eq!(scene_seed(16, "flat"), scene_seed(16, "flat"));
    }
}
