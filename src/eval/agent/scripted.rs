//! The scripted agent: the question's [`Plan`] (from the grammar in [`super::parse`]) executed
//! through the tools, as a careful agent would, within the question's budget.
//!
//! - Every referring expression goes to `ground` without its relations ("the blue chair" for "the
//!   blue chair closest to the cup"). The measured handles whose label names the phrase's class are
//!   its candidates: those in view, and, when the phrase has no colour or size words (which only the
//!   VLM can judge), those seen earlier; a box the VLM drew that the server could not measure
//!   names the measured record of the class in its bearing. A phrase whose colour or size words
//!   leave nothing is grounded again as its bare class, records seen earlier before those in view
//!   (the VLM has just declined these under the phrase's words). When none is measured, the agent first
//!   `verify_present`s the class (once an episode: it enters the detector's vocabulary, so that
//!   exploring records it), then `explore`s (it stops when the question's phrases have been seen)
//!   and grounds again, at most [`ScriptedParams::explores_per_phrase`] times. Records seen earlier
//!   only under a coarser or finer label are a guess, taken when that search finds nothing. A
//!   phrase is not grounded twice from the same pose (the answer had is reused). An expression
//!   resolved once keeps its referent. A phrase still without candidates (a small object the VLM
//!   misses from afar) is looked for from beside what the question places it by: the agent drives
//!   to the nearest [`ScriptedParams::look_near_places`] referents it relates to ("the armchair
//!   closest to the remote"), or anchors it is related by ("the binder near the printer stand"),
//!   and grounds it at each.
//! - A comparative or a size word presupposes several instances: with fewer than two candidates
//!   the agent explores once more and grounds again before ranking (size words rank by the
//!   measured boxes' volume or height).
//! - Relations are resolved in order: closest / farthest through the `nearest` / `farthest` tools
//!   (geometry decides); on, under, above, near, between and "with X on it" over the boxes the
//!   results carry, with the thresholds of [`ScriptedParams`].
//! - Instruction following: keep-outs first (`between` gives a passage handle for "the path
//!   between"), grounded from where the robot stands without exploring, and again before a drive
//!   once the robot has explored since ("avoid the X" keeps away from every candidate of the
//!   phrase); then each clause in order: `drive_to` the object, or the
//!   passage of "pass between", every drive avoiding the keep-outs known by then; a drive that
//!   reports `moved` is continued.
//! - A destination or referent reached that rests on one VLM box, or was taken as its bare class,
//!   is grounded again from beside it (one look, the phrase with its colour and size words): a
//!   record the look does not see again was a false sighting (a VLM box of another object, or a
//!   same-class object of another colour), is dropped, and the phrase resolved again
//!   ([`ScriptedParams::confirm_on_arrival`]).
//! - Object reference: the referent is driven to (a closer look refines its box), then published.
//!   Numerical: the phrase is grounded, the scene explored once more for instances out of view, the
//!   anchor of an on / near / under / above relation orbited (instances round it are seen from
//!   several sides), the relation applied, and the distinct handles published as a count.
//!
//! A question the grammar cannot parse is reported (`Ending::Unparsed`), never guessed; a phrase
//! that never resolves ends the episode with `Ending::GaveUp`, after publishing what it has for an
//! answer kind. The budget is the server's: a `question_budget_spent` refusal ends the episode.

use std::collections::BTreeMap;

use rmcp::model::CallToolResult;
use serde_json::{Value, json};

use super::outcome::AgentOutcome;
use super::parse::{SizeSense, size_sense};
use super::plan::{Action, Clause, Plan, RefExpr, Relation};
use super::session::{AgentSession, refusal_code};
use crate::eval::corpus::QuestionKind;
use crate::eval::episode::{Answer, AnswerBox, Ending};
use crate::geometry::{OrientedBox, Vec2, Vec3, footprint_gap_m};

/// The scripted agent's judgement, in one place.
#[derive(Debug, Clone, PartialEq)]
pub struct ScriptedParams {
    /// `explore` calls spent on one phrase that will not resolve before giving up on it. 2: ours.
    pub explores_per_phrase: u32,
    /// `drive_to` calls on one target while it reports `moved`. 3: ours.
    pub drive_continues: u32,
    /// "On": the referent's bottom within this of the anchor's top (m). 0.25: ours.
    pub on_gap_m: f64,
    /// "On" / "under" / "above": the referent's centre within the anchor's footprint grown by this
    /// (m). 0.15: ours.
    pub over_margin_m: f64,
    /// "Near": footprints at most this far apart (m). 1.0: the design's near margin.
    pub near_m: f64,
    /// "Between A and B": the referent's centre at most this far from the segment joining their
    /// centres, and projecting inside it (m). 1.0: ours.
    pub between_lateral_m: f64,
    /// `model_metric` arm: the side of the cube answered at the model's position (m). 0.5: ours.
    pub model_metric_cube_m: f64,
    /// Object reference: drive to the referent before publishing, to see it from close by.
    pub approach_before_publish: bool,
    /// When a phrase with colour or size words grounds nothing, ground its bare class.
    pub drop_attributes_when_empty: bool,
    /// Of a bare class grounded that way, take the records seen earlier (whose colour nobody has
    /// judged) before those in view: the VLM just looked at those in the same image and did not
    /// box them under the phrase's words. On.
    pub prefer_unjudged: bool,
    /// Numerical with an on / near / under / above relation: `orbit` the anchor before counting,
    /// so that instances round it are seen (and measured) from several sides.
    pub orbit_anchor_before_count: bool,
    /// A box the VLM drew for the phrase but the server could not measure (a gate refused it)
    /// names the measured record of the class whose bearing from the robot is within this of the
    /// box's (degrees). It keeps the VLM's judgement of colour and size words ("the white bed")
    /// when the lift cannot range the box from here. 8: ours, about a face's box half-width at 3 m.
    pub bearing_match_deg: f64,
    /// Instruction following: explore for an object the route is only to keep away from
    /// ("avoid the X", "avoiding the path between X and Y"). Off: a keep-out is grounded from
    /// where the robot stands, and again before each drive (the robot sees more as it goes), but
    /// the explores are spent on the destinations; an object never seen is not a keep-out the
    /// agent can honour anyway, and exploring for it cost whole questions their budget.
    pub explore_for_keep_outs: bool,
    /// Before the first `explore` for a phrase that grounds nothing, `verify_present` its class
    /// once: it places the class in the detector's vocabulary (the server's instructions: "expand_vocab
    /// for each object class in the question"; a class outside the prior of 100 is otherwise
    /// never recorded while exploring, and explore cannot stop on it), lowers its admission
    /// threshold (small objects) and re-checks the recent frames. On: one call (30 s of think
    /// time) that makes the explores after it able to find the object.
    pub verify_before_explore: bool,
    /// `ground` the same phrase again from the same pose (within 1 cm and 1 degree) only by
    /// reusing the answer already had: the same image and phrase get the same boxes, and a call
    /// costs 30 s of think time. On.
    pub reuse_ground_at_rest: bool,
    /// A phrase that presupposes several instances of its class ("the chair closest to the
    /// door", "the large lamp") with fewer than two candidates gets one explore (an episode) and
    /// a second `ground` before it is ranked; so does a comparative whose anchor took explores to
    /// find (a `ground` from where the robot then is). On: ranking one candidate ranks nothing.
    pub explore_for_comparatives: bool,
    /// "Avoid the X": keep away from every candidate the phrase grounded to, not only the first
    /// (the VLM may box two "beige armchairs", or the colour may go unconfirmed and leave the
    /// class); a destination among them is not avoided on the way to it. On: a keep-out wrongly
    /// honoured costs a detour, one wrongly missed costs a constraint.
    pub avoid_every_candidate: bool,
    /// When a phrase's only candidates are records seen earlier under a coarser or finer label
    /// (the detector's "cabinet" for "the vanity cabinet", not confirmed by the VLM in view),
    /// `verify_present` the phrase and explore once before settling for them. On.
    pub look_past_guesses: bool,
    /// A count whose spatial relation to a singular anchor leaves nothing ("How many chairs are
    /// near the bowl?" with no chair near the bowl taken) tries the anchor phrase's other
    /// candidates, then explores once (after a `verify_present` of the anchor's class) and
    /// grounds the anchor and the counted phrase again. The question presupposes an anchor with
    /// something round it; a VLM false positive or a wrong-colour box taken as the anchor has
    /// nothing. On.
    pub recount_over_other_anchors: bool,
    /// A phrase that grounds nothing after its explores (a mug, a remote: small, and missed by
    /// the VLM from across the room) is looked for from beside the objects the question places
    /// it by: the referents of "the desk with a mug on it", "the armchair closest to the remote",
    /// "the bowl between the vase and the cup", or the anchors of "the binder near the printer
    /// stand". The agent drives to the nearest of them, up to this many, and grounds the phrase
    /// at each. 2: ours (a visit costs two calls, about a minute of think time). 0 turns it off.
    pub look_near_places: usize,
    /// A destination or referent reached that rests on one VLM box (a record of one view, seen
    /// by `ground` alone: it may be another object boxed as the phrase) or that was taken as the
    /// phrase's bare class when its colour or size words found nothing from afar is grounded
    /// again from beside it: from close by the real one is in plain view. When the phrase (with
    /// its colour and size words) does not see it again (no box on its record, within
    /// [`ScriptedParams::confirm_gap_m`] of it, or in its direction), the record is dropped for
    /// the episode and the phrase resolved again (exploring if need be), at most this many
    /// times a clause. 1: ours (a look costs a `ground`, 30 s of think time). 0 turns it off.
    pub confirm_on_arrival: u32,
    /// A box seen from beside the target within this footprint gap of its record is the target
    /// seen again (fusion may have given the new view another handle) (m). 0.3: ours.
    pub confirm_gap_m: f64,
    /// Only a target whose box centre lies within this horizontal distance of the robot, and whose
    /// top stands at least [`ScriptedParams::confirm_min_top_m`] high, is judged by the look: a low
    /// object close by can sit under the camera's view, and a drive that ended far off sees little
    /// (m). 4.0: ours.
    pub confirm_within_m: f64,
    /// See [`ScriptedParams::confirm_within_m`] (m, map z). 0.3: ours.
    pub confirm_min_top_m: f64,
}

impl Default for ScriptedParams {
    fn default() -> Self {
        Self {
            explores_per_phrase: 2,
            drive_continues: 3,
            on_gap_m: 0.25,
            over_margin_m: 0.15,
            near_m: 1.0,
            between_lateral_m: 1.0,
            model_metric_cube_m: 0.5,
            approach_before_publish: true,
            drop_attributes_when_empty: true,
            prefer_unjudged: true,
            explore_for_keep_outs: false,
            orbit_anchor_before_count: true,
            bearing_match_deg: 8.0,
            verify_before_explore: true,
            reuse_ground_at_rest: true,
            explore_for_comparatives: true,
            avoid_every_candidate: true,
            look_past_guesses: true,
            recount_over_other_anchors: true,
            look_near_places: 2,
            confirm_on_arrival: 1,
            confirm_gap_m: 0.3,
            confirm_within_m: 4.0,
            confirm_min_top_m: 0.3,
        }
    }
}

/// Parse `question` and execute it.
pub async fn run(session: &mut AgentSession, question: &str) -> AgentOutcome {
    match super::parse::parse(question) {
        Ok(plan) => run_plan(session, &plan, &ScriptedParams::default()).await,
        Err(e) => AgentOutcome {
            answer: Answer::default(),
            ending: Ending::Unparsed {
                error: e.to_string(),
            },
            plan: None,
        },
    }
}

/// Execute a parsed question.
pub async fn run_plan(
    session: &mut AgentSession,
    plan: &Plan,
    params: &ScriptedParams,
) -> AgentOutcome {
    let mut agent = Scripted {
        session,
        params,
        known: BTreeMap::new(),
        approached: Default::default(),
        soft: false,
        counting: false,
        resolved: BTreeMap::new(),
        keep_out_pass: false,
        explored: 0,
        verified: Default::default(),
        looked_near: Default::default(),
        widened: Default::default(),
        only_guesses: false,
        explore_exhausted: false,
        pose: None,
        grounded: BTreeMap::new(),
        in_view: Vec::new(),
        live_bearings_deg: Vec::new(),
        words_unjudged: Default::default(),
        confirmed: Default::default(),
        rejected: Default::default(),
        answer: Answer::default(),
    };
    let result = match plan.kind {
        QuestionKind::InstructionFollowing => agent.instruct(&plan.clauses).await,
        QuestionKind::ObjectReference => agent.find(&plan.clauses).await,
        QuestionKind::Numerical => agent.count(&plan.clauses).await,
    };
    let ending = match result {
        Ok(()) => Ending::Agent,
        Err(Stop::Budget) => Ending::Budget,
        Err(Stop::GaveUp(reason)) => Ending::GaveUp { reason },
    };
    AgentOutcome {
        answer: agent.answer,
        ending,
        plan: Some(plan.clone()),
    }
}

/// Why the agent stopped early.
#[derive(Debug, Clone, PartialEq)]
enum Stop {
    /// The question's budget is spent: only `publish` would still be served.
    Budget,
    GaveUp(String),
}

/// An object as the agent knows it from results.
#[derive(Debug, Clone, PartialEq)]
struct Known {
    handle: String,
    label: String,
    bbox: Option<OrientedBox>,
    /// Seen in more than one view, or by the detector or `orbit` (the result's `views` and
    /// `seen_by`; a server that does not say is trusted): not a lone VLM box.
    corroborated: bool,
}

struct Scripted<'s> {
    session: &'s mut AgentSession,
    params: &'s ScriptedParams,
    /// Every measured object any result has shown, by handle.
    known: BTreeMap<String, Known>,
    /// Phrases whose relation anchor the agent has already driven to.
    approached: std::collections::BTreeSet<String>,
    /// Rank by how nearly a spatial relation holds instead of filtering by it.
    soft: bool,
    /// Counting: a singular anchor ("near the white bed") is one object, not every candidate.
    counting: bool,
    /// Referents already resolved, by expression.
    resolved: BTreeMap<String, Known>,
    /// Resolving keep-outs: no explores (unless [`ScriptedParams::explore_for_keep_outs`]).
    keep_out_pass: bool,
    /// `explore` calls made so far.
    explored: u32,
    /// Phrases already widened by an explore ([`ScriptedParams::explore_for_comparatives`]).
    widened: std::collections::BTreeSet<String>,
    /// Whether the latest `ground` gave only guesses: records seen earlier whose label is a
    /// coarser or finer class than the phrase's head.
    only_guesses: bool,
    /// An explore stopped on a coverage plateau without moving: no more explores are sent.
    explore_exhausted: bool,
    /// Classes already passed to `verify_present`.
    verified: std::collections::BTreeSet<String>,
    /// Phrases already looked for beside the objects the question places them by
    /// ([`ScriptedParams::look_near_places`]).
    looked_near: std::collections::BTreeSet<String>,
    /// The robot's pose in the latest result that gave one (x, y m; yaw deg); `None` after a
    /// motion call whose result gave none.
    pose: Option<[f64; 3]>,
    /// The latest `ground` answer per phrase, with the pose it was taken from.
    grounded: BTreeMap<String, ([f64; 3], CallToolResult)>,
    /// The records the latest `ground` saw in view (its measured candidates and the records its
    /// unmeasured boxes point at), whatever their labels.
    in_view: Vec<String>,
    /// The bearings (from the robot's heading, degrees) of every box the latest `ground` answered,
    /// measured or not.
    live_bearings_deg: Vec<f64>,
    /// Records taken as a phrase's bare class when its colour or size words found nothing: the
    /// VLM has not judged those words on them.
    words_unjudged: std::collections::BTreeSet<String>,
    /// Targets already looked at from beside them ([`ScriptedParams::confirm_on_arrival`]).
    confirmed: std::collections::BTreeSet<String>,
    /// Records a look from beside them did not see again: never a candidate again this episode.
    rejected: std::collections::BTreeSet<String>,
    answer: Answer,
}

/// The tools that move the robot.
const MOTION_TOOLS: &[&str] = &["drive_to", "explore", "orbit"];

/// A result's pose object (`{"x", "y", "yaw_deg"}`) as [x, y, yaw].
fn pose_of(v: &Value) -> Option<[f64; 3]> {
    Some([v["x"].as_f64()?, v["y"].as_f64()?, v["yaw_deg"].as_f64()?])
}

/// Whether any of `bearings_deg` (boxes of a `ground` answer, from the heading of the robot at
/// `pose` = [x, y, yaw deg]) points at `b`: within its angular half-width from there plus
/// `tolerance_deg`. A box the lift could not measure, in the target's direction, is the VLM seeing
/// it too.
fn boxed_towards(
    b: &OrientedBox,
    pose: [f64; 3],
    bearings_deg: &[f64],
    tolerance_deg: f64,
) -> bool {
    let here = Vec2::new(pose[0], pose[1]);
    let d = b.centre.xy().distance(here);
    let to = (b.centre.xy() - here).angle().to_degrees() - pose[2];
    let half = (b.size.x.max(b.size.y) / 2.0)
        .atan2(d.max(0.1))
        .to_degrees();
    bearings_deg
        .iter()
        .any(|bd| ((to - bd + 180.0).rem_euclid(360.0) - 180.0).abs() <= half + tolerance_deg)
}

/// The expression's bare class: its head without colour or size words or relations.
fn bare(e: &RefExpr) -> RefExpr {
    RefExpr {
        phrase: e.head.clone(),
        attributes: Vec::new(),
        relations: Vec::new(),
        ..e.clone()
    }
}

/// A referent that did not resolve is `fallback`; a spent budget still stops the episode.
fn unresolved_or<T>(r: Result<T, Stop>, fallback: T) -> Result<T, Stop> {
    match r {
        Err(Stop::GaveUp(_)) => Ok(fallback),
        other => other,
    }
}

/// A referent that did not resolve is `None`.
fn unresolved_is_none(r: Result<Known, Stop>) -> Result<Option<Known>, Stop> {
    unresolved_or(r.map(Some), None)
}

/// A result's structured content (refusals included).
fn content(r: &CallToolResult) -> Value {
    r.structured_content.clone().unwrap_or(Value::Null)
}

fn box_of(v: &Value) -> Option<OrientedBox> {
    let f = |k: &str, i: usize| v.get(k)?.get(i)?.as_f64();
    Some(OrientedBox::new(
        Vec3::new(f("centre", 0)?, f("centre", 1)?, f("centre", 2)?),
        Vec3::new(f("size", 0)?, f("size", 1)?, f("size", 2)?),
        v.get("yaw_deg")?.as_f64()?.to_radians(),
    ))
}

/// Whether a record's label names the phrase's head class: the head itself, or the head's last
/// word when the record was labelled by the coarser class ("table" for "coffee table"). An
/// "armchair" does not name "chair".
fn names(label: &str, head: &str) -> bool {
    let norm = |s: &str| s.trim().to_lowercase();
    let (l, h) = (norm(label), norm(head));
    l == h || h.ends_with(&format!(" {l}")) || l.ends_with(&format!(" {h}"))
}

impl Scripted<'_> {
    /// Call a tool; a spent budget stops the episode (the caller may still publish).
    async fn call(&mut self, tool: &str, args: Value) -> Result<CallToolResult, Stop> {
        let r = self
            .session
            .call(tool, args)
            .await
            .map_err(|e| Stop::GaveUp(format!("{tool}: {e}")))?;
        if r.is_error == Some(true) && refusal_code(&r) == "question_budget_spent" {
            return Err(Stop::Budget);
        }
        let v = r.structured_content.as_ref().unwrap_or(&Value::Null);
        let reported = pose_of(&v["pose"]).or_else(|| pose_of(&v["robot"]));
        if reported.is_some() || MOTION_TOOLS.contains(&tool) {
            self.pose = reported;
        }
        Ok(r)
    }

    fn learn(&mut self, v: &Value) {
        let (Some(handle), Some(label)) = (
            v.get("handle").and_then(Value::as_str),
            v.get("label").and_then(Value::as_str),
        ) else {
            return;
        };
        if v.get("measured").and_then(Value::as_bool) != Some(true)
            || self.rejected.contains(handle)
        {
            return;
        }
        let views = v.get("views").and_then(Value::as_u64);
        let by_ground_alone = v
            .get("seen_by")
            .and_then(Value::as_array)
            .is_some_and(|s| s.iter().all(|x| x.as_str() == Some("ground")));
        self.known.insert(
            handle.to_string(),
            Known {
                handle: handle.to_string(),
                label: label.to_string(),
                bbox: v.get("box").and_then(box_of),
                corroborated: !(views == Some(1) && by_ground_alone),
            },
        );
    }

    /// `ground` the expression's phrase: the measured candidates naming its class (in view first,
    /// then, without colour or size words, those seen earlier).
    async fn ground(&mut self, e: &RefExpr) -> Result<Vec<Known>, Stop> {
        let same_place = |a: &[f64; 3], b: &[f64; 3]| {
            (a[0] - b[0]).hypot(a[1] - b[1]) <= 0.01
                && ((a[2] - b[2] + 180.0).rem_euclid(360.0) - 180.0).abs() <= 1.0
        };
        let again = match (self.pose, self.grounded.get(&e.phrase)) {
            (Some(now), Some((at, r)))
                if self.params.reuse_ground_at_rest && same_place(&now, at) =>
            {
                Some(r.clone())
            }
            _ => None,
        };
        let r = match again {
            Some(r) => r,
            None => {
                // `ground` does not move the robot: a refusal (nothing in view) was had from
                // where it stood before the call.
                let before = self.pose;
                let r = self.call("ground", json!({ "phrase": e.phrase })).await?;
                // An answer, or "nothing matches"; never a transient refusal (no camera frame).
                let lasting = r.is_error != Some(true) || refusal_code(&r) == "nothing_found";
                if let Some(at) = pose_of(&content(&r)["robot"])
                    .or(before)
                    .filter(|_| lasting)
                {
                    self.grounded.insert(e.phrase.clone(), (at, r.clone()));
                }
                r
            }
        };
        if r.is_error == Some(true) {
            return Ok(Vec::new());
        }
        let v = content(&r);
        let live: Vec<Value> = v["candidates"].as_array().cloned().unwrap_or_default();
        let earlier: Vec<Value> = v["earlier_seen"].as_array().cloned().unwrap_or_default();
        for c in live.iter().chain(&earlier) {
            self.learn(c);
        }
        let pick = |rows: &[Value], known: &BTreeMap<String, Known>| -> Vec<Known> {
            rows.iter()
                .filter_map(|c| known.get(c.get("handle")?.as_str()?))
                .cloned()
                .collect()
        };
        let mut out = pick(&live, &self.known);
        add_new(&mut out, self.by_bearing(&v, &live, &e.head));
        self.in_view = out.iter().map(|k| k.handle.clone()).collect();
        self.live_bearings_deg = live
            .iter()
            .filter_map(|c| c.get("bearing_deg").and_then(Value::as_f64))
            .collect();
        if e.attributes.is_empty() {
            // Seen earlier is the detector's label alone (the VLM has not confirmed the phrase):
            // only a label naming the class counts ("coffee table" is no "side table").
            let mut named = pick(&earlier, &self.known);
            named.retain(|k| names(&k.label, &e.head));
            add_new(&mut out, named);
        }
        // Prefer the records labelled as the class itself, then those a coarser or finer label
        // names; any other label only when nothing else is.
        let exact = |k: &Known| k.label.trim().eq_ignore_ascii_case(e.head.trim());
        if out.iter().any(exact) {
            out.retain(exact);
        } else if out.iter().any(|k| names(&k.label, &e.head)) {
            out.retain(|k| names(&k.label, &e.head));
        }
        self.only_guesses = !out.is_empty()
            && out
                .iter()
                .all(|k| !exact(k) && !self.in_view.contains(&k.handle));
        Ok(out)
    }

    /// The measured records that the unmeasured boxes of a `ground` result (`v`, its `live`
    /// candidates) point at: for each, the record naming `head` nearest in bearing from the robot,
    /// within [`ScriptedParams::bearing_match_deg`].
    fn by_bearing(&self, v: &Value, live: &[Value], head: &str) -> Vec<Known> {
        let robot = &v["robot"];
        let (Some(rx), Some(ry), Some(yaw)) = (
            robot["x"].as_f64(),
            robot["y"].as_f64(),
            robot["yaw_deg"].as_f64(),
        ) else {
            return Vec::new();
        };
        // Most confident box first: a singular phrase takes the first.
        let mut boxes: Vec<&Value> = live
            .iter()
            .filter(|c| c.get("measured").and_then(Value::as_bool) != Some(true))
            .collect();
        let confidence = |c: &Value| c.get("confidence").and_then(Value::as_f64).unwrap_or(0.0);
        boxes.sort_by(|a, b| confidence(b).total_cmp(&confidence(a)));
        let mut out: Vec<Known> = Vec::new();
        for c in boxes {
            let Some(bearing) = c.get("bearing_deg").and_then(Value::as_f64) else {
                continue;
            };
            let off = |k: &Known| {
                let b = k.bbox?;
                let to = (b.centre.xy() - Vec2::new(rx, ry)).angle().to_degrees() - yaw;
                let d = (to - bearing + 180.0).rem_euclid(360.0) - 180.0;
                Some(d.abs())
            };
            let best = self
                .known
                .values()
                .filter(|k| names(&k.label, head))
                .filter_map(|k| Some((off(k)?, k)))
                .filter(|(d, _)| *d <= self.params.bearing_match_deg)
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if let Some((_, k)) = best
                && !out.iter().any(|o| o.handle == k.handle)
            {
                out.push(k.clone());
            }
        }
        out
    }

    /// `explore` once, avoiding `avoid`; whether it could run.
    /// Once an explore has stopped on a coverage plateau without moving (nothing unseen is left
    /// within reach), later explores are not sent: each would cost think time to say the same.
    async fn explore(&mut self, avoid: &[String]) -> Result<bool, Stop> {
        if !self.session.allows("explore") || self.explore_exhausted {
            return Ok(false);
        }
        self.explored += 1;
        let r = self.call("explore", json!({ "avoid": avoid })).await?;
        if r.is_error == Some(true) {
            return Ok(false);
        }
        let v = content(&r);
        if let Some(new) = v["new"].as_array() {
            for n in new {
                self.learn(n);
            }
        }
        if v["stopped"] == "coverage_plateau" && v["elapsed_s"].as_f64() == Some(0.0) {
            self.explore_exhausted = true;
        }
        Ok(v["stopped"] != "navigation_cutoff")
    }

    /// `verify_present` the expression's class, once an episode (see
    /// [`ScriptedParams::verify_before_explore`]): the measured record it found, when its label
    /// names the class.
    async fn verify(&mut self, e: &RefExpr) -> Result<Vec<Known>, Stop> {
        let class = e.head.trim().to_lowercase();
        if !self.params.verify_before_explore
            || !self.session.allows("verify_present")
            || !self.verified.insert(class.clone())
        {
            return Ok(Vec::new());
        }
        let r = self
            .call("verify_present", json!({ "phrase": class }))
            .await?;
        if r.is_error == Some(true) {
            return Ok(Vec::new());
        }
        let v = content(&r);
        if v["found"] != true || v["measured"] != true {
            return Ok(Vec::new());
        }
        let (Some(handle), Some(label)) = (v["handle"].as_str(), v["label"].as_str()) else {
            return Ok(Vec::new());
        };
        // The server's matcher placed the phrase on a class ("mini fridge" on "refrigerator"): a
        // record of that class is the phrase's, as is one whose label names the head.
        let class_of_phrase = v["class"]
            .as_str()
            .is_some_and(|c| c.eq_ignore_ascii_case(label));
        if !(names(label, &e.head) || class_of_phrase) {
            return Ok(Vec::new());
        }
        let k = Known {
            handle: handle.to_string(),
            label: label.to_string(),
            bbox: box_of(&v["bbox"]),
            // The detector's re-check found it.
            corroborated: true,
        };
        if k.bbox.is_none() || self.rejected.contains(&k.handle) {
            return Ok(Vec::new());
        }
        self.known.insert(k.handle.clone(), k.clone());
        Ok(vec![k])
    }

    /// The candidates of an expression's phrase, exploring while there are none (after one
    /// `verify_present` of its class).
    async fn candidates(&mut self, e: &RefExpr, avoid: &[String]) -> Result<Vec<Known>, Stop> {
        let mut found = self.ground_or_class(e).await?;
        // Only records seen earlier under a coarser or finer label ("cabinet" for "vanity
        // cabinet"): a guess, kept for when a look for the phrase itself finds nothing.
        let mut guesses = Vec::new();
        if self.only_guesses && self.params.look_past_guesses {
            guesses = std::mem::take(&mut found);
        }
        if found.is_empty() {
            found = self.verify(e).await?;
            found.retain(|k| !guesses.iter().any(|g| g.handle == k.handle));
        }
        let mut explores = 0;
        let allowed = if self.keep_out_pass && !self.params.explore_for_keep_outs {
            0
        } else if guesses.is_empty() {
            self.params.explores_per_phrase
        } else {
            self.params.explores_per_phrase.min(1)
        };
        while found.is_empty() && explores < allowed {
            explores += 1;
            if !self.explore(avoid).await? {
                break;
            }
            found = self.ground_or_class(e).await?;
            if !guesses.is_empty() && self.only_guesses {
                add_new(&mut guesses, std::mem::take(&mut found));
            }
        }
        if found.is_empty()
            && self.may_look_near(e)
            && let Some(anchor) = e.relations.iter().find_map(placing_anchor)
        {
            let places = Box::pin(self.resolve_set(anchor, avoid)).await?;
            found = self.look_near(e, &places, avoid).await?;
        }
        if found.is_empty() {
            found = guesses;
        }
        Ok(found)
    }

    /// Look for `e` from beside `places` ([`ScriptedParams::look_near_places`]), nearest to the
    /// robot first, once a phrase: the candidates the first visit that grounds any finds.
    async fn look_near(
        &mut self,
        e: &RefExpr,
        places: &[Known],
        avoid: &[String],
    ) -> Result<Vec<Known>, Stop> {
        if !self.may_look_near(e) {
            return Ok(Vec::new());
        }
        self.looked_near.insert(e.phrase.clone());
        let here = self.pose.map(|p| Vec2::new(p[0], p[1]));
        let mut by_distance: Vec<(f64, &Known)> = places
            .iter()
            .filter_map(|k| {
                let c = k.bbox?.centre.xy();
                Some((here.map_or(0.0, |h| h.distance(c)), k))
            })
            .collect();
        by_distance.sort_by(|a, b| a.0.total_cmp(&b.0));
        for (_, place) in by_distance.into_iter().take(self.params.look_near_places) {
            self.drive(&place.handle, avoid).await?;
            let found = self.ground_or_class(e).await?;
            if !found.is_empty() {
                return Ok(found);
            }
        }
        Ok(Vec::new())
    }

    /// The anchor of a comparative over `set`: looked for beside the set's members when it
    /// resolves to nothing for "closest to", not for "farthest from" (which is not beside them).
    async fn comparative_anchor(
        &mut self,
        rel: &Relation,
        anchor: &RefExpr,
        set: &[Known],
        avoid: &[String],
    ) -> Result<Known, Stop> {
        if matches!(rel, Relation::Closest { .. }) {
            self.resolve_anchor(anchor, set, avoid).await
        } else {
            Box::pin(self.resolve_one(anchor, avoid)).await
        }
    }

    /// Whether `e` may still be looked for beside other objects: on, not resolving keep-outs,
    /// `drive_to` allowed, not done for the phrase yet.
    fn may_look_near(&self, e: &RefExpr) -> bool {
        self.params.look_near_places > 0
            && !self.keep_out_pass
            && self.session.allows("drive_to")
            && !self.looked_near.contains(&e.phrase)
    }

    /// The one referent of anchor `e` of a relation over `set`; when it resolves to nothing, `e`
    /// is looked for beside the members of `set` ([`Self::look_near`]).
    async fn resolve_anchor(
        &mut self,
        e: &RefExpr,
        set: &[Known],
        avoid: &[String],
    ) -> Result<Known, Stop> {
        match Box::pin(self.resolve_one(e, avoid)).await {
            Err(Stop::GaveUp(why)) => {
                let found = self.look_near(e, set, avoid).await?;
                let k = found.into_iter().next().ok_or(Stop::GaveUp(why))?;
                let key = serde_json::to_string(e).unwrap_or_else(|_| e.phrase.clone());
                self.resolved.insert(key, k.clone());
                Ok(k)
            }
            other => other,
        }
    }

    /// `ground` the phrase; when its colour or size words leave nothing (the VLM could not
    /// confirm them from here), the bare class's candidates: a same-class object is a better bet
    /// than minutes of exploring. Those seen earlier come first
    /// ([`ScriptedParams::prefer_unjudged`]): the ones in view are in the image the VLM just
    /// declined under the phrase's words.
    async fn ground_or_class(&mut self, e: &RefExpr) -> Result<Vec<Known>, Stop> {
        let found = self.ground(e).await?;
        if !found.is_empty() || e.attributes.is_empty() || !self.params.drop_attributes_when_empty {
            return Ok(found);
        }
        let mut found = self.ground(&bare(e)).await?;
        self.words_unjudged
            .extend(found.iter().map(|k| k.handle.clone()));
        if self.params.prefer_unjudged {
            // Stable: each group keeps the order ground gave it.
            found.sort_by_key(|k| self.in_view.contains(&k.handle));
        }
        Ok(found)
    }

    /// Every referent of `e`: its candidates, narrowed by each relation in turn. When the
    /// relations leave nothing, the agent drives to the first relation's anchor once (a box
    /// measured from afar can be wrong, and what rests on it may be out of sight) and tries again.
    async fn resolve_set(&mut self, e: &RefExpr, avoid: &[String]) -> Result<Vec<Known>, Stop> {
        let set = self.narrowed(e, avoid).await?;
        if !set.is_empty() || e.relations.is_empty() || !self.approached.insert(e.phrase.clone()) {
            return Ok(set);
        }
        let Some(anchor) = e.relations[0].anchors().first().map(|a| (*a).clone()) else {
            return Ok(set);
        };
        let Ok(a) = Box::pin(self.resolve_one(&anchor, avoid)).await else {
            return Ok(set);
        };
        self.drive(&a.handle, avoid).await?;
        self.narrowed(e, avoid).await
    }

    async fn narrowed(&mut self, e: &RefExpr, avoid: &[String]) -> Result<Vec<Known>, Stop> {
        let formed = self.explored;
        let mut set = self.candidates(e, avoid).await?;
        if let Some(size) = e.attributes.iter().find_map(|a| size_sense(a))
            && !set.is_empty()
        {
            self.widen(e, &mut set, "", avoid).await?;
            rank_by_size(&mut set, size);
        }
        if let Some(rel @ (Relation::Closest { anchor } | Relation::Farthest { anchor })) =
            e.relations.first()
            && !set.is_empty()
        {
            set = self.gathered(e, rel, anchor, set, formed, avoid).await?;
        }
        for rel in &e.relations {
            if set.is_empty() {
                break;
            }
            set = Box::pin(self.relate(set, rel, avoid)).await?;
        }
        Ok(set)
    }

    /// A comparative ranks the referent among the instances of its class, so the set it ranks
    /// should hold them (see [`ScriptedParams::explore_for_comparatives`]): when resolving the
    /// anchor took explores since the set was formed (at explore count `formed`), the phrase is
    /// grounded again from where the robot now is; and "the X closest to the Y" presupposes
    /// several Xs, so with fewer than two the agent explores once for the phrase and grounds again.
    async fn gathered(
        &mut self,
        e: &RefExpr,
        rel: &Relation,
        anchor: &RefExpr,
        mut set: Vec<Known>,
        formed: u32,
        avoid: &[String],
    ) -> Result<Vec<Known>, Stop> {
        let a = self.comparative_anchor(rel, anchor, &set, avoid).await?;
        if self.explored != formed {
            add_new(&mut set, self.ground_or_class(e).await?);
        }
        self.widen(e, &mut set, &a.handle, avoid).await?;
        Ok(set)
    }

    /// With fewer than two candidates besides `except` where the phrase presupposes several
    /// (a comparative, a size word), explore once for the phrase (an episode) and ground again.
    async fn widen(
        &mut self,
        e: &RefExpr,
        set: &mut Vec<Known>,
        except: &str,
        avoid: &[String],
    ) -> Result<(), Stop> {
        let others = set.iter().filter(|k| k.handle != except).count();
        if others >= 2
            || self.keep_out_pass
            || !self.params.explore_for_comparatives
            || !self.widened.insert(e.phrase.clone())
        {
            return Ok(());
        }
        if self.explore(avoid).await? {
            let more = self.ground_or_class(e).await?;
            add_new(set, more);
        }
        Ok(())
    }

    /// The one referent of `e` (the first of several: in view before seen earlier). When no
    /// candidate meets a spatial relation strictly (a box measured from afar is often off by more
    /// than the thresholds), the candidate that comes nearest to meeting it is taken.
    /// An expression resolved once keeps its referent for the episode (handles are stable), so an
    /// anchor named twice costs no second `ground`.
    async fn resolve_one(&mut self, e: &RefExpr, avoid: &[String]) -> Result<Known, Stop> {
        let key = serde_json::to_string(e).unwrap_or_else(|_| e.phrase.clone());
        if let Some(k) = self.resolved.get(&key) {
            return Ok(k.clone());
        }
        let set = self.resolve_set(e, avoid).await?;
        let found = match set.into_iter().next() {
            Some(k) => Some(k),
            None => {
                self.soft = true;
                let soft = self.narrowed(e, avoid).await;
                self.soft = false;
                soft?.into_iter().next()
            }
        };
        let k = found.ok_or_else(|| Stop::GaveUp(format!("nothing resolved {:?}", e.phrase)))?;
        self.resolved.insert(key, k.clone());
        Ok(k)
    }

    /// Narrow `set` by one relation.
    async fn relate(
        &mut self,
        set: Vec<Known>,
        rel: &Relation,
        avoid: &[String],
    ) -> Result<Vec<Known>, Stop> {
        let p = self.params.clone();
        let soft = self.soft;
        match rel {
            Relation::Closest { anchor } | Relation::Farthest { anchor } => {
                let a = self.comparative_anchor(rel, anchor, &set, avoid).await?;
                let set: Vec<Known> = set.into_iter().filter(|k| k.handle != a.handle).collect();
                if set.len() <= 1 {
                    return Ok(set);
                }
                let tool = if matches!(rel, Relation::Closest { .. }) {
                    "nearest"
                } else {
                    "farthest"
                };
                let handles: Vec<&str> = set.iter().map(|k| k.handle.as_str()).collect();
                let r = self
                    .call(tool, json!({ "candidates": handles, "anchor": a.handle }))
                    .await?;
                let chosen = content(&r)["handle"].as_str().map(str::to_string);
                Ok(match chosen {
                    Some(h) if r.is_error != Some(true) => {
                        set.into_iter().filter(|k| k.handle == h).collect()
                    }
                    _ => set,
                })
            }
            Relation::Between { a, b } => {
                let a = self.resolve_anchor(a, &set, avoid).await?;
                let b = self.resolve_anchor(b, &set, avoid).await?;
                let (Some(ba), Some(bb)) = (a.bbox, b.bbox) else {
                    return Ok(set);
                };
                let (pa, pb) = (ba.centre.xy(), bb.centre.xy());
                let mut scored: Vec<(f64, Known)> = set
                    .into_iter()
                    .filter(|k| k.handle != a.handle && k.handle != b.handle)
                    .filter_map(|k| {
                        let c = k.bbox?.centre.xy();
                        let lateral = between_offset(pa, pb, c)?;
                        (lateral <= p.between_lateral_m).then_some((lateral, k))
                    })
                    .collect();
                scored.sort_by(|x, y| x.0.total_cmp(&y.0));
                Ok(scored.into_iter().map(|(_, k)| k).collect())
            }
            Relation::On { anchor }
            | Relation::Under { anchor }
            | Relation::Above { anchor }
            | Relation::Near { anchor } => {
                let anchors = if self.counting && !anchor.plural {
                    let a = self.resolve_anchor(anchor, &set, avoid).await?;
                    // Its latest box (an orbit refits it).
                    vec![self.known.get(&a.handle).cloned().unwrap_or(a)]
                } else {
                    let mut anchors = Box::pin(self.resolve_set(anchor, avoid)).await?;
                    if anchors.is_empty() {
                        anchors = self.look_near(anchor, &set, avoid).await?;
                    }
                    anchors
                };
                Ok(related_to(set, rel, &anchors, soft, &p))
            }
            Relation::With { object } => {
                let mut things = Box::pin(self.resolve_set(object, avoid)).await?;
                if things.is_empty() {
                    things = self.look_near(object, &set, avoid).await?;
                }
                let on = Relation::On {
                    anchor: object.clone(),
                };
                Ok(set
                    .into_iter()
                    .filter(|k| {
                        let Some(kb) = k.bbox else { return false };
                        things.iter().any(|t| {
                            t.handle != k.handle
                                && t.bbox
                                    .and_then(|tb| spatial(&on, &tb, &kb, &p))
                                    .is_some_and(|(_, holds)| holds)
                        })
                    })
                    .collect())
            }
        }
    }

    /// Drive to `handle` avoiding `avoid`, continuing while it reports `moved`; whether it
    /// arrived.
    async fn drive(&mut self, handle: &str, avoid: &[String]) -> Result<bool, Stop> {
        for _ in 0..self.params.drive_continues.max(1) {
            let r = self
                .call("drive_to", json!({ "handle": handle, "avoid": avoid }))
                .await?;
            if r.is_error == Some(true) {
                let code = refusal_code(&r);
                if code == "navigation_cutoff" {
                    return Err(Stop::GaveUp("navigation cutoff".into()));
                }
                return Ok(false);
            }
            let status = &content(&r)["status"];
            if status != "moved" {
                return Ok(status == "arrived");
            }
        }
        Ok(false)
    }

    /// Drive to the referent of `e` (first `target`) avoiding `avoid` (the target itself aside: a
    /// keep-out that took every candidate of its phrase may hold the destination), looking at it
    /// from beside it on arrival ([`ScriptedParams::confirm_on_arrival`]): a target the look does
    /// not see again is dropped and `e` resolved again. Returns the referent last driven to.
    async fn reach(
        &mut self,
        e: &RefExpr,
        mut target: Known,
        avoid: &[String],
    ) -> Result<Known, Stop> {
        for attempt in 0..=self.params.confirm_on_arrival {
            let keep_out: Vec<String> = avoid
                .iter()
                .filter(|h| **h != target.handle)
                .cloned()
                .collect();
            let arrived = self.drive(&target.handle, &keep_out).await?;
            if attempt == self.params.confirm_on_arrival
                || !arrived
                || self.confirm(e, &target).await?
            {
                break;
            }
            self.reject(&target.handle);
            match unresolved_is_none(self.resolve_one(e, avoid).await)? {
                Some(k) => target = k,
                None => break,
            }
        }
        Ok(target)
    }

    /// Whether a look from where the robot stands sees `target` again (see
    /// [`ScriptedParams::confirm_on_arrival`]); `true` when it cannot judge.
    async fn confirm(&mut self, e: &RefExpr, target: &Known) -> Result<bool, Stop> {
        let (Some(p), Some(b)) = (self.pose, target.bbox) else {
            return Ok(true);
        };
        // Judged: a lone VLM box, or a record whose colour or size words nobody confirmed.
        let lone = self
            .known
            .get(&target.handle)
            .is_some_and(|k| !k.corroborated);
        let words = !e.attributes.is_empty() && self.words_unjudged.contains(&target.handle);
        let here = Vec2::new(p[0], p[1]);
        let d = b.centre.xy().distance(here);
        if !(lone || words)
            || d > self.params.confirm_within_m
            || b.z_max() < self.params.confirm_min_top_m
            || !self.session.allows("ground")
            || !self.confirmed.insert(target.handle.clone())
        {
            return Ok(true);
        }
        // The phrase as the question gives it: from close by the VLM judges its colour and size
        // words too, so a same-class object of another colour is not the referent either.
        self.ground(e).await?;
        let gap = self.params.confirm_gap_m;
        let fused = self.in_view.iter().any(|h| {
            *h == target.handle
                || self
                    .known
                    .get(h)
                    .and_then(|k| k.bbox)
                    .is_some_and(|kb| footprint_gap_m(&kb, &b) <= gap)
        });
        let towards = boxed_towards(
            &b,
            p,
            &self.live_bearings_deg,
            self.params.bearing_match_deg,
        );
        Ok(fused || towards)
    }

    /// Drop a record a look did not see again: never a candidate again this episode.
    fn reject(&mut self, handle: &str) {
        self.rejected.insert(handle.to_string());
        self.known.remove(handle);
        self.resolved.retain(|_, k| k.handle != handle);
    }

    /// Instruction following: keep-outs, then each clause in order; keep-outs not resolved at the
    /// start are tried again before each drive.
    async fn instruct(&mut self, clauses: &[Clause]) -> Result<(), Stop> {
        let mut avoid: Vec<String> = Vec::new();
        let mut pending: Vec<&Clause> = clauses.iter().filter(|c| c.action.is_keep_out()).collect();
        let mut tried = None;
        self.resolve_keep_outs(&mut pending, &mut avoid, &mut tried)
            .await?;
        for c in clauses.iter().filter(|c| !c.action.is_keep_out()) {
            match (c.action, c.objects.as_slice()) {
                (Action::PassBetween, [a, b]) => {
                    let a = self.resolve_one(a, &avoid).await?;
                    let b = self.resolve_one(b, &avoid).await?;
                    self.resolve_keep_outs(&mut pending, &mut avoid, &mut tried)
                        .await?;
                    let r = self
                        .call("between", json!({ "a": a.handle, "b": b.handle }))
                        .await?;
                    match content(&r)["passage"].as_str() {
                        Some(p) if r.is_error != Some(true) => {
                            let p = p.to_string();
                            self.drive(&p, &avoid).await?;
                        }
                        _ => {
                            return Err(Stop::GaveUp(format!(
                                "no passage between {} and {}",
                                a.handle, b.handle
                            )));
                        }
                    }
                }
                (_, [e]) => {
                    let x = self.resolve_one(e, &avoid).await?;
                    self.resolve_keep_outs(&mut pending, &mut avoid, &mut tried)
                        .await?;
                    self.reach(e, x, &avoid).await?;
                }
                (action, objects) => {
                    return Err(Stop::GaveUp(format!(
                        "a {action:?} clause with {} objects",
                        objects.len()
                    )));
                }
            }
        }
        Ok(())
    }

    /// Resolve the keep-out clauses in `pending` into `avoid` (a passage handle or an object
    /// handle), dropping each that resolves; without exploring unless
    /// [`ScriptedParams::explore_for_keep_outs`]. `tried` holds the explore count at the last
    /// attempt: nothing is grounded again until the robot has explored since.
    async fn resolve_keep_outs(
        &mut self,
        pending: &mut Vec<&Clause>,
        avoid: &mut Vec<String>,
        tried: &mut Option<u32>,
    ) -> Result<(), Stop> {
        if pending.is_empty() || *tried == Some(self.explored) {
            return Ok(());
        }
        self.keep_out_pass = true;
        let mut left = Vec::new();
        let mut outcome = Ok(());
        for c in pending.drain(..) {
            match self.resolve_keep_out(c, avoid).await {
                Ok(true) => {}
                Ok(false) => left.push(c),
                Err(stop) => {
                    outcome = Err(stop);
                    break;
                }
            }
        }
        self.keep_out_pass = false;
        *tried = Some(self.explored);
        *pending = left;
        outcome
    }

    /// One keep-out clause into `avoid`; whether it resolved.
    async fn resolve_keep_out(
        &mut self,
        c: &Clause,
        avoid: &mut Vec<String>,
    ) -> Result<bool, Stop> {
        match (c.action, c.objects.as_slice()) {
            (Action::AvoidBetween, [a, b]) => {
                let (Some(a), Some(b)) = (
                    unresolved_is_none(self.resolve_one(a, avoid).await)?,
                    unresolved_is_none(self.resolve_one(b, avoid).await)?,
                ) else {
                    return Ok(false);
                };
                let r = self
                    .call("between", json!({ "a": a.handle, "b": b.handle }))
                    .await?;
                match content(&r)["passage"].as_str() {
                    Some(p) if r.is_error != Some(true) => {
                        avoid.push(p.to_string());
                        Ok(true)
                    }
                    _ => Ok(false),
                }
            }
            (Action::AvoidNear, [x]) => {
                let Some(k) = unresolved_is_none(self.resolve_one(x, avoid).await)? else {
                    return Ok(false);
                };
                let mut keep_out = vec![k];
                if x.relations.is_empty() && self.params.avoid_every_candidate {
                    // The same phrase from the same place: the answer already had.
                    let set = unresolved_or(self.narrowed(x, avoid).await, Vec::new())?;
                    add_new(&mut keep_out, set);
                }
                for k in keep_out {
                    if !avoid.contains(&k.handle) {
                        avoid.push(k.handle);
                    }
                }
                Ok(true)
            }
            // Not a keep-out this agent knows how to honour: nothing to retry.
            _ => Ok(true),
        }
    }

    /// `publish`, served even after the budget is spent (so not through [`Self::call`]): the
    /// result's structured content, or why it was refused.
    async fn publish(&mut self, args: Value) -> Result<Value, Stop> {
        let r = self
            .session
            .call("publish", args)
            .await
            .map_err(|e| Stop::GaveUp(format!("publish: {e}")))?;
        if r.is_error == Some(true) {
            return Err(Stop::GaveUp(format!(
                "publish refused: {}",
                refusal_code(&r)
            )));
        }
        Ok(content(&r))
    }

    /// Object reference: resolve, look from close by, publish.
    async fn find(&mut self, clauses: &[Clause]) -> Result<(), Stop> {
        let Some(e) = first_object(clauses, Action::Find) else {
            return Err(Stop::GaveUp("no referring expression to find".into()));
        };
        let target = self.resolve_one(e, &[]).await;
        let target = match target {
            Ok(t) => t,
            // Budget spent or nothing resolved: answer the best candidate of the phrase, if any.
            Err(stop) => {
                let fallback = self
                    .known
                    .values()
                    .find(|k| names(&k.label, &e.head))
                    .cloned();
                match fallback {
                    Some(k) => {
                        self.publish_object(&k).await?;
                        return Err(stop);
                    }
                    None => return Err(stop),
                }
            }
        };
        let mut target = target;
        if self.params.approach_before_publish && !self.session.options.model_metric {
            match self.reach(e, target.clone(), &[]).await {
                Ok(t) => target = t,
                Err(stop) => {
                    // The closer look failed (navigation cut off, budget spent): the referent
                    // stands.
                    self.publish_object(&target).await?;
                    return Err(stop);
                }
            }
        }
        self.publish_object(&target).await
    }

    async fn publish_object(&mut self, k: &Known) -> Result<(), Stop> {
        if self.session.options.model_metric {
            // The model's own answer: a fixed cube where the handle's box is centred (at the
            // model's distance on the model-range server), not the graph's box.
            if let Some(b) = k.bbox {
                let s = self.params.model_metric_cube_m;
                self.answer.marker = Some(AnswerBox {
                    centre: [b.centre.x, b.centre.y, b.centre.z],
                    size: [s, s, s],
                    yaw_deg: 0.0,
                });
            }
            return Ok(());
        }
        let v = self
            .publish(json!({ "handles": [k.handle], "mode": "object" }))
            .await?;
        self.answer.marker = v.get("box").and_then(|b| {
            let o = box_of(b)?;
            Some(AnswerBox {
                centre: [o.centre.x, o.centre.y, o.centre.z],
                size: [o.size.x, o.size.y, o.size.z],
                yaw_deg: b.get("yaw_deg")?.as_f64()?,
            })
        });
        Ok(())
    }

    /// A count that related nothing to its anchor (see
    /// [`ScriptedParams::recount_over_other_anchors`]): the instances of `seen` related to the
    /// first other candidate of the anchor phrase that has any, looking once more (verify, explore,
    /// ground both phrases again) when none has. `seen` holds the latest boxes.
    async fn recount(
        &mut self,
        bare: &RefExpr,
        rel: &Relation,
        anchor: &RefExpr,
        mut seen: Vec<Known>,
    ) -> Result<Vec<Known>, Stop> {
        let p = self.params.clone();
        let first_with_any = |seen: &[Known], anchors: &[Known]| {
            anchors
                .iter()
                .map(|a| {
                    one_per_object(related_to(
                        seen.to_vec(),
                        rel,
                        std::slice::from_ref(a),
                        false,
                        &p,
                    ))
                })
                .find(|s| !s.is_empty())
                .unwrap_or_default()
        };
        let mut anchors = self.ground_or_class(anchor).await?;
        let set = first_with_any(&seen, &anchors);
        if !set.is_empty() {
            return Ok(set);
        }
        add_new(&mut anchors, self.verify(anchor).await?);
        if !self.explore(&[]).await? {
            return Ok(first_with_any(&seen, &anchors));
        }
        add_new(&mut seen, self.ground(bare).await?);
        add_new(&mut anchors, self.ground_or_class(anchor).await?);
        let (seen, anchors) = (self.latest(seen), self.latest(anchors));
        Ok(first_with_any(&seen, &anchors))
    }

    /// Each record as the agent knows it now: its latest box (a closer look or an orbit refits
    /// what it measures).
    fn latest(&self, ks: Vec<Known>) -> Vec<Known> {
        ks.into_iter()
            .map(|k| self.known.get(&k.handle).cloned().unwrap_or(k))
            .collect()
    }

    /// Numerical: every instance of the phrase, seen now or after one more look round, narrowed by
    /// the relations, published as a count.
    async fn count(&mut self, clauses: &[Clause]) -> Result<(), Stop> {
        let Some(e) = first_object(clauses, Action::Count) else {
            return Err(Stop::GaveUp("nothing to count".into()));
        };
        let unrelated = RefExpr {
            relations: Vec::new(),
            ..e.clone()
        };
        let mut seen = self.candidates(&unrelated, &[]).await?;
        if self.explore(&[]).await? {
            let more = self.ground(&unrelated).await?;
            add_new(&mut seen, more);
        }
        // Instances round an anchor ("chairs near the table", "pillows on the bed") are often not
        // measurable from one place: too close, they lie below the lidar's field; from one side,
        // the anchor hides some. Circle the anchor once and ground again.
        let anchor = e
            .relations
            .iter()
            .find(|r| {
                matches!(
                    r,
                    Relation::On { .. }
                        | Relation::Near { .. }
                        | Relation::Under { .. }
                        | Relation::Above { .. }
                )
            })
            .and_then(|r| r.anchors().first().map(|a| (*a).clone()));
        if let Some(anchor) = anchor.filter(|_| self.params.orbit_anchor_before_count)
            && self.session.allows("orbit")
            && let Ok(a) = Box::pin(self.resolve_one(&anchor, &[])).await
        {
            let r = self.call("orbit", json!({ "handle": a.handle })).await?;
            if r.is_error != Some(true) {
                if let Some(k) = self.known.get_mut(&a.handle) {
                    k.bbox = content(&r).get("box_after").and_then(box_of).or(k.bbox);
                }
                let more = self.ground(&unrelated).await?;
                add_new(&mut seen, more);
            }
        }
        let seen = self.latest(seen);
        let mut set = seen.clone();
        self.counting = true;
        for rel in &e.relations {
            if set.is_empty() {
                break;
            }
            set = self.relate(set, rel, &[]).await?;
        }
        self.counting = false;
        // Between keeps the nearest to the segment first; a count keeps every one inside it.
        let mut set = one_per_object(set);
        if set.is_empty()
            && !seen.is_empty()
            && self.params.recount_over_other_anchors
            && let [rel] = e.relations.as_slice()
            && let Some(anchor) = singular_spatial_anchor(rel)
        {
            set = self.recount(&unrelated, rel, anchor, seen).await?;
        }
        // Nothing found is an answer too (zero), and a published answer may be right.
        let handles: Vec<&str> = set.iter().map(|k| k.handle.as_str()).collect();
        let v = self
            .publish(json!({ "handles": handles, "mode": "count" }))
            .await?;
        self.answer.count = v["count"].as_i64();
        Ok(())
    }
}

/// A counted record this many times shorter than another instance of its class, floating above
/// its lower [`FRAGMENT_FLOAT_FRACTION`], is a piece of an object (see [`one_per_object`]). 2.5:
/// ours.
const FRAGMENT_HEIGHT_RATIO: f64 = 2.5;
/// See [`FRAGMENT_HEIGHT_RATIO`]: 0.3 of the taller instance's height (a chair's seat is at about
/// 0.45 of its height, a stool's top at its top). Ours.
const FRAGMENT_FLOAT_FRACTION: f64 = 0.3;

/// The anchor of a relation that places its referent beside the anchor (on, under, above, near,
/// closest to, between: the first of the pair), where a referent not found from afar is looked for.
fn placing_anchor(rel: &Relation) -> Option<&RefExpr> {
    match rel {
        Relation::On { anchor }
        | Relation::Under { anchor }
        | Relation::Above { anchor }
        | Relation::Near { anchor }
        | Relation::Closest { anchor } => Some(anchor),
        Relation::Between { a, .. } => Some(a),
        Relation::Farthest { .. } | Relation::With { .. } => None,
    }
}

/// The anchor of an on / near / under / above relation to one object ("near the bowl").
fn singular_spatial_anchor(rel: &Relation) -> Option<&RefExpr> {
    match rel {
        Relation::On { anchor }
        | Relation::Near { anchor }
        | Relation::Under { anchor }
        | Relation::Above { anchor } => (!anchor.plural).then_some(anchor),
        _ => None,
    }
}

/// A count's records, one per object: a record whose box centre lies inside a larger record's box
/// (a chair's back fused apart from its seat, seen from another side) is that record's object, not
/// a second one; so is a flat piece floating above the lower [`FRAGMENT_FLOAT_FRACTION`] of
/// another instance of its class that is [`FRAGMENT_HEIGHT_RATIO`] times taller (a seat, a back
/// or a top measured apart, from afar).
/// Stacked things (books on books) keep their centres outside each other's boxes and their
/// heights alike.
fn one_per_object(set: Vec<Known>) -> Vec<Known> {
    let inside_larger = |k: &Known| {
        let Some(kb) = k.bbox else { return false };
        set.iter().any(|o| {
            o.handle != k.handle
                && o.bbox.is_some_and(|ob| {
                    (ob.volume() > kb.volume() && ob.contains(kb.centre))
                        || (ob.size.z >= FRAGMENT_HEIGHT_RATIO * kb.size.z
                            && kb.z_min() >= ob.z_min() + FRAGMENT_FLOAT_FRACTION * ob.size.z)
                })
        })
    };
    let keep: Vec<bool> = set.iter().map(|k| !inside_larger(k)).collect();
    set.into_iter()
        .zip(keep)
        .filter_map(|(k, keep)| keep.then_some(k))
        .collect()
}

/// Append the records of `more` not already in `seen`; one already there takes `more`'s box (the
/// later result's: a closer look or an orbit refits it).
fn add_new(seen: &mut Vec<Known>, more: Vec<Known>) {
    for k in more {
        match seen.iter_mut().find(|s| s.handle == k.handle) {
            Some(s) => *s = k,
            None => seen.push(k),
        }
    }
}

/// Order `set` as a size word asks (stable: the order results gave breaks ties); records without
/// a box last.
fn rank_by_size(set: &mut [Known], size: SizeSense) {
    let measure = |k: &Known| {
        k.bbox.map(|b| {
            let m = if size.by_height {
                b.size.z
            } else {
                b.size.x * b.size.y * b.size.z
            };
            if size.largest { -m } else { m }
        })
    };
    let key = |k: &Known| measure(k).unwrap_or(f64::INFINITY);
    set.sort_by(|a, b| key(a).total_cmp(&key(b)));
}

/// The object of the first clause with `action`.
fn first_object(clauses: &[Clause], action: Action) -> Option<&RefExpr> {
    clauses
        .iter()
        .find(|c| c.action == action)
        .and_then(|c| c.objects.first())
}

/// The members of `set` standing in the spatial relation `rel` to some anchor in `anchors` (other
/// than themselves), best first; with `soft`, every measured member, ranked by how nearly it holds.
fn related_to(
    set: Vec<Known>,
    rel: &Relation,
    anchors: &[Known],
    soft: bool,
    p: &ScriptedParams,
) -> Vec<Known> {
    let boxes: Vec<(&str, OrientedBox)> = anchors
        .iter()
        .filter_map(|k| Some((k.handle.as_str(), k.bbox?)))
        .collect();
    let mut scored: Vec<(f64, Known)> = set
        .into_iter()
        .filter_map(|k| {
            let kb = k.bbox?;
            let best = boxes
                .iter()
                .filter(|(h, _)| *h != k.handle)
                .filter_map(|(_, ab)| {
                    let (cost, holds) = spatial(rel, &kb, ab, p)?;
                    (holds || soft).then_some(cost)
                })
                .fold(f64::INFINITY, f64::min);
            best.is_finite().then_some((best, k))
        })
        .collect();
    scored.sort_by(|x, y| x.0.total_cmp(&y.0));
    scored.into_iter().map(|(_, k)| k).collect()
}

/// How far `c` lies from the segment `a`-`b`, when it projects inside it (strictly between the
/// two ends, 5% margin each side); `None` outside.
fn between_offset(a: Vec2, b: Vec2, c: Vec2) -> Option<f64> {
    let d = b - a;
    let len2 = d.dot(d);
    if len2 <= 1e-9 {
        return None;
    }
    let t = (c - a).dot(d) / len2;
    (0.05..=0.95).contains(&t).then(|| (a + d * t).distance(c))
}

/// How nearly `k` stands in the spatial relation to `anchor` (a cost, smaller is better: metres
/// of violation plus how well it holds) and whether it holds within the thresholds; `None` for a
/// relation that is not spatial.
fn spatial(
    rel: &Relation,
    k: &OrientedBox,
    anchor: &OrientedBox,
    p: &ScriptedParams,
) -> Option<(f64, bool)> {
    let off = anchor.distance_xy(k.centre.xy());
    let over = off <= p.over_margin_m;
    let excess = |v: f64, limit: f64| (v - limit).max(0.0);
    Some(match rel {
        Relation::On { .. } => {
            let gap = (k.z_min() - anchor.z_max()).abs();
            (off + gap, over && gap <= p.on_gap_m)
        }
        Relation::Under { .. } => {
            let rise = excess(k.z_max(), anchor.z_max() + p.on_gap_m);
            let holds = over && k.centre.z < anchor.centre.z && rise == 0.0;
            (off + rise, holds)
        }
        Relation::Above { .. } => {
            let sink = excess(anchor.z_max() - p.on_gap_m, k.z_min());
            (off + sink, over && sink == 0.0)
        }
        Relation::Near { .. } => {
            let gap = footprint_gap_m(k, anchor);
            (gap, gap <= p.near_m)
        }
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube(x: f64, y: f64, z: f64, s: f64) -> OrientedBox {
        OrientedBox::new(Vec3::new(x, y, z), Vec3::new(s, s, s), 0.0)
    }

    #[test]
    fn a_box_towards_the_target_counts_as_seeing_it() {
        // A 2.4 m counter 1.5 m ahead and to the left of a robot facing +y: it spans about
        // +-34 degrees about its bearing of +34 degrees (left of the heading), +-42 with the 8.
        let counter = OrientedBox::new(Vec3::new(-1.0, 1.5, 0.45), Vec3::new(2.4, 0.6, 0.9), 0.0);
        let pose = [0.0, 0.0, 90.0];
        assert!(boxed_towards(&counter, pose, &[60.0], 8.0));
        assert!(boxed_towards(&counter, pose, &[-5.0], 8.0));
        assert!(!boxed_towards(&counter, pose, &[-40.0], 8.0));
        assert!(!boxed_towards(&counter, pose, &[], 8.0));
        // Wrapped: a target behind at -175 degrees and a box at +178 are 7 degrees apart.
        let behind = OrientedBox::new(Vec3::new(-3.0, -0.26, 0.45), Vec3::new(0.2, 0.2, 0.9), 0.0);
        assert!(boxed_towards(&behind, [0.0, 0.0, 0.0], &[178.0], 8.0));
        assert!(!boxed_towards(&behind, [0.0, 0.0, 0.0], &[-150.0], 8.0));
    }

    #[test]
    fn size_words_rank_by_volume_or_height() {
        let k = |h: &str, size: [f64; 3]| Known {
            handle: h.into(),
            label: "lamp".into(),
            bbox: Some(OrientedBox::new(
                Vec3::new(0.0, 0.0, 1.0),
                Vec3::new(size[0], size[1], size[2]),
                0.0,
            )),
            corroborated: true,
        };
        let none = Known {
            bbox: None,
            ..k("none", [1.0; 3])
        };
        // a: 0.5 m3, 0.5 tall; b: 0.2 m3, 2 tall; c: 0.008 m3, 0.2 tall.
        let set = vec![
            none.clone(),
            k("c", [0.2, 0.2, 0.2]),
            k("a", [1.0, 1.0, 0.5]),
            k("b", [0.1, 1.0, 2.0]),
        ];
        let order = |word: &str| {
            let mut s = set.clone();
            rank_by_size(&mut s, size_sense(word).unwrap());
            s.into_iter().map(|k| k.handle).collect::<Vec<_>>()
        };
        assert_eq!(order("large"), ["a", "b", "c", "none"]);
        assert_eq!(order("smallest"), ["c", "b", "a", "none"]);
        assert_eq!(order("tall"), ["b", "a", "c", "none"]);
        assert_eq!(order("shorter"), ["c", "a", "b", "none"]);
        assert_eq!(size_sense("blue"), None);
        assert_eq!(
            size_sense("Tiny"),
            Some(SizeSense {
                largest: false,
                by_height: false
            })
        );
    }

    #[test]
    fn a_count_keeps_one_record_per_object() {
        let known = |h: &str, b: OrientedBox| Known {
            handle: h.into(),
            label: "chair".into(),
            bbox: Some(b),
            corroborated: true,
        };
        let seat = OrientedBox::new(Vec3::new(0.0, 0.0, 0.48), Vec3::new(0.6, 0.56, 0.97), 0.0);
        // The back fused apart: its centre inside the seat's box.
        let back = OrientedBox::new(Vec3::new(0.08, 0.19, 0.83), Vec3::new(0.8, 0.4, 0.28), 0.0);
        let beside = OrientedBox::new(Vec3::new(0.0, 0.8, 0.48), Vec3::new(0.6, 0.56, 0.97), 0.0);
        // Stacked: the upper box's centre above the lower box.
        let lower = cube(3.0, 0.0, 0.1, 0.2);
        let upper = cube(3.0, 0.0, 0.3, 0.2);
        let set = vec![
            known("seat", seat),
            known("back", back),
            known("beside", beside),
            known("lower", lower),
            known("upper", upper),
        ];
        let kept: Vec<String> = one_per_object(set.clone())
            .into_iter()
            .map(|k| k.handle)
            .collect();
        assert_eq!(kept, ["seat", "beside", "lower", "upper"]);
        // A flat piece at seat height beside a whole chair: the seat of another chair measured
        // apart, not an instance. A short chair standing on the floor stays.
        let piece = OrientedBox::new(Vec3::new(5.0, 0.0, 0.8), Vec3::new(0.8, 0.25, 0.28), 0.0);
        let stool = OrientedBox::new(Vec3::new(7.0, 0.0, 0.2), Vec3::new(0.4, 0.4, 0.35), 0.0);
        let mut more = set;
        more.push(known("piece", piece));
        more.push(known("stool", stool));
        let kept: Vec<String> = one_per_object(more).into_iter().map(|k| k.handle).collect();
        assert_eq!(kept, ["seat", "beside", "lower", "upper", "stool"]);
    }

    #[test]
    fn spatial_relations_follow_the_boxes() {
        let p = ScriptedParams::default();
        let anchor = OrientedBox::new(Vec3::new(0.0, 0.0, 0.375), Vec3::new(1.2, 0.8, 0.75), 0.0);
        let anchor_rel = RefExpr {
            phrase: "table".into(),
            head: "table".into(),
            attributes: vec![],
            relations: vec![],
            plural: false,
        };
        let on = Relation::On {
            anchor: anchor_rel.clone(),
        };
        let under = Relation::Under {
            anchor: anchor_rel.clone(),
        };
        let near = Relation::Near {
            anchor: anchor_rel.clone(),
        };
        let above = Relation::Above { anchor: anchor_rel };
        let holds = |r: &Relation, k: &OrientedBox| {
            spatial(r, k, &anchor, &p).is_some_and(|(_, holds)| holds)
        };
        // A cup resting on the table top (bottom at 0.75 m, over the footprint).
        let cup = cube(0.3, 0.1, 0.8, 0.1);
        assert!(holds(&on, &cup));
        assert!(!holds(&under, &cup));
        // A box on the floor under the table.
        let bin = cube(0.0, 0.0, 0.15, 0.3);
        assert!(holds(&under, &bin));
        assert!(!holds(&on, &bin));
        // A chair beside it: near (0.3 m gap), not on.
        let chair = cube(1.2, 0.0, 0.45, 0.9 - 0.3);
        assert!(holds(&near, &chair));
        assert!(!holds(&on, &chair));
        // A lamp hanging 1 m over the table is above it.
        let lamp = cube(0.0, 0.0, 1.9, 0.3);
        assert!(holds(&above, &lamp));
        // 3 m away is not near.
        assert!(!holds(&near, &cube(3.5, 0.0, 0.4, 0.5)));
    }

    #[test]
    fn between_is_inside_the_segment() {
        let (a, b) = (Vec2::new(0.0, 0.0), Vec2::new(4.0, 0.0));
        assert_eq!(between_offset(a, b, Vec2::new(2.0, 0.5)), Some(0.5));
        assert_eq!(between_offset(a, b, Vec2::new(5.0, 0.0)), None);
        assert_eq!(between_offset(a, b, Vec2::new(-0.5, 0.0)), None);
        assert_eq!(between_offset(a, a, Vec2::new(1.0, 0.0)), None);
    }

    #[test]
    fn labels_name_their_class_and_not_kin() {
        assert!(names("chair", "chair"));
        assert!(names("Chair", "chair"));
        assert!(names("table", "coffee table"));
        assert!(names("coffee table", "table"));
        assert!(!names("armchair", "chair"));
        assert!(!names("table lamp", "lamp table"));
    }
}
