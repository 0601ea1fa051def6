//! Object reference end to end, driven through the navigator's tools by the test as an agent would
//! (issue #5, "Done when"): for each hand-written "find the X closest to the Y" question in
//! `fixtures/questions/closest.json`, on one robot per scene that answers the scene's questions in
//! turn (`begin_question` between them: the graph keeps what earlier questions' drives saw, the
//! vocabulary and the question's clock start again): expand_vocab X and Y; ground Y; while no
//! measured Y is held, explore (it stops when the question's phrases have all been seen) and
//! ground again, then verify_present Y; drive_to the anchor, so the robot looks round it; ground X
//! and Y; `nearest`; when the nearest X stands more than 3 m from the Y, explore once more and ask
//! again, and if it still does, verify_present X (a small one under the detector's floor) and
//! drive to what it finds, to measure it from close by; publish.
//! The agent reads labels (an "armchair" is not a "chair" when chairs were seen) and the
//! `nav://graph` resource's observation counts (a record seen in one or two frames is doubted).
//! The published box must clear 3D IoU 0.1 with the ground-truth answer in at least 60% of the
//! questions (the paper's full loop: 22%).

use std::collections::BTreeMap;
use std::time::Instant;

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::eval::wiring::SimSession;
use embodied_nav_mcp::geometry::{OrientedBox, Vec3, iou_3d};
use embodied_nav_mcp::mcp::results::{
    ComparativeResult, DriveResult, ExploreResult, ExploreStop, GroundResult, PublishResult,
    VerifyResult, graph_json,
};
use embodied_nav_mcp::motion::controller_model;
use embodied_nav_mcp::nav::{Navigator, NoControl};
use embodied_nav_mcp::perception::vlm_client::VlmClient;
use embodied_nav_mcp::sim::scene::Scene;
use embodied_nav_mcp::sim::vlm::{SimVlm, VlmParams};
use embodied_nav_mcp::world::comparative::Extreme;
use embodied_nav_mcp::world::graph::normalise_label;
use serde::Deserialize;

use crate::support::tour::fixture;

#[derive(Debug, Deserialize)]
struct Question {
    scene: String,
    question: String,
    target: String,
    anchor: String,
}

#[derive(Debug, Deserialize)]
struct Questions {
    questions: Vec<Question>,
}

fn box_of(b: &embodied_nav_mcp::mcp::results::BoxOut) -> OrientedBox {
    OrientedBox::new(
        Vec3::new(b.centre[0], b.centre[1], b.centre[2]),
        Vec3::new(b.size[0], b.size[1], b.size[2]),
        b.yaw_deg.to_radians(),
    )
}

/// The ground-truth anchor and answer (scoring only): the target-labelled object nearest the
/// (unique) anchor, centre to centre.
fn truth(scene: &Scene, q: &Question) -> (OrientedBox, OrientedBox) {
    let anchor = scene
        .objects
        .iter()
        .find(|o| o.label == q.anchor)
        .map(|o| o.bbox())
        .expect("the anchor is in the scene");
    let answer = scene
        .objects
        .iter()
        .filter(|o| o.label == q.target)
        .map(|o| o.bbox())
        .min_by(|a, b| {
            (a.centre - anchor.centre)
                .norm()
                .total_cmp(&(b.centre - anchor.centre).norm())
        })
        .expect("the target is in the scene");
    (anchor, answer)
}

/// Whether a record's label names the phrase's class: the phrase itself, or its head noun when the
/// record was labelled by a coarser class (a "counter" seen before "kitchen counter" was added to
/// the vocabulary). An "armchair" does not name "chair", nor a "table" "table lamp".
fn names(label: &str, phrase: &str) -> bool {
    let (l, p) = (normalise_label(label), normalise_label(phrase));
    l == p || p.ends_with(&format!(" {l}"))
}

/// The measured handles of a `ground` result, as an agent reads them: those whose label names the
/// phrase's class when there are any, else every measured handle. In view first, then seen earlier.
fn measured_handles(r: &GroundResult, phrase: &str) -> Vec<String> {
    let all: Vec<(&String, &String)> = r
        .candidates
        .iter()
        .filter(|c| c.measured)
        .map(|c| (&c.handle, &c.label))
        .chain(
            r.earlier_seen
                .iter()
                .filter(|e| e.measured)
                .map(|e| (&e.handle, &e.label)),
        )
        .collect();
    let named = all.iter().any(|(_, l)| names(l, phrase));
    all.into_iter()
        .filter(|(_, l)| !named || names(l, phrase))
        .map(|(h, _)| h.clone())
        .collect()
}

/// Observation counts by handle, from the `nav://graph` resource an MCP client reads.
fn observations(s: &Navigator) -> BTreeMap<String, u64> {
    let g = graph_json(s);
    g["objects"]
        .as_array()
        .map(|v| {
            v.iter()
                .filter_map(|o| {
                    Some((
                        o["handle"].as_str()?.to_string(),
                        o["observations"].as_u64()?,
                    ))
                })
                .collect()
        })
        .unwrap_or_default()
}

/// Fewest frames a record must have been seen in to be believed when better-seen records of the
/// phrase exist: a record seen once or twice is more often a detector's confusion (or a VLM box
/// lifted onto its neighbour) than an object.
const MIN_OBSERVATIONS: u64 = 3;

/// The handles an agent believes, from [`measured_handles`].
fn believed(s: &Navigator, seen: Vec<String>) -> Vec<String> {
    let obs = observations(s);
    let count = |h: &String| obs.get(h).copied().unwrap_or(0);
    let kept: Vec<String> = seen
        .iter()
        .filter(|h| count(h) >= MIN_OBSERVATIONS)
        .cloned()
        .collect();
    if kept.is_empty() { seen } else { kept }
}

/// The agent looks further when the nearest candidate stands farther than this from the anchor
/// (m): "closest to the Y" answers stand round the Y, within a room's half-width.
const LOOK_AGAIN_M: f64 = 3.0;

/// Wall time spent in each kind of tool call (to see where the test's time goes).
#[derive(Default)]
struct Spent {
    ground_s: f64,
    explore_s: f64,
    drive_s: f64,
}

fn timed<T>(acc: &mut f64, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    *acc += t.elapsed().as_secs_f64();
    out
}

/// What one question came to, for the per-question table.
struct Outcome {
    iou: Option<f64>,
    why: String,
    explore_calls: u32,
    platform_s: f64,
}

/// The anchor the agent takes: the first measured `ground` handle for Y that is not a candidate X.
fn ground_anchor(
    s: &mut Navigator,
    rt: &tokio::runtime::Runtime,
    client: &VlmClient,
    q: &Question,
    exclude: &[String],
    spent: &mut Spent,
) -> Option<String> {
    let y = timed(&mut spent.ground_s, || {
        rt.block_on(s.ground(&q.anchor, client))
            .map(|o| GroundResult::from(&o))
    })
    .ok()?;
    let handles: Vec<String> = measured_handles(&y, &q.anchor)
        .into_iter()
        .filter(|h| !exclude.contains(h))
        .collect();
    // "The Y" is one object: the record seen in the most frames.
    let obs = observations(s);
    handles
        .iter()
        .enumerate()
        .max_by_key(|(i, h)| (obs.get(*h).copied().unwrap_or(0), std::cmp::Reverse(*i)))
        .map(|(_, h)| h.clone())
}

/// One question through the tools, as the module doc says. Returns the IoU of the published box
/// with the answer, or why there was none.
fn ask(
    s: &mut Navigator,
    rt: &tokio::runtime::Runtime,
    client: &VlmClient,
    scene: &Scene,
    q: &Question,
    explore_calls: &mut u32,
    spent: &mut Spent,
) -> Result<(f64, String), String> {
    s.begin_question().map_err(|e| e.code().to_string())?;
    s.expand_vocab(&q.target)
        .map_err(|e| format!("expand {}: {}", q.target, e.code()))?;
    s.expand_vocab(&q.anchor)
        .map_err(|e| format!("expand {}: {}", q.anchor, e.code()))?;
    let mut anchor = ground_anchor(s, rt, client, q, &[], spent);
    while anchor.is_none() && *explore_calls < 12 {
        let r = timed(&mut spent.explore_s, || {
            s.explore(&[], &mut NoControl)
                .map(|o| ExploreResult::from(&o))
        })
        .map_err(|e| format!("explore: {}", e.code()))?;
        *explore_calls += 1;
        if r.stopped == ExploreStop::Found {
            anchor = ground_anchor(s, rt, client, q, &[], spent);
        } else if r.stopped != ExploreStop::StepBudget {
            anchor = ground_anchor(s, rt, client, q, &[], spent);
            break;
        }
    }
    if anchor.is_none() {
        // Explored and still not seen: the detector may have scored it under its floor.
        let v = s
            .verify_present(&q.anchor)
            .map(|o| VerifyResult::from(&o))
            .map_err(|e| format!("verify_present: {}", e.code()))?;
        if v.found && v.measured {
            anchor = v.handle;
        }
    }
    let anchor = anchor.ok_or("no measured anchor")?;
    // Look round the anchor from close by: the robot's own view of what stands near it.
    let d = timed(&mut spent.drive_s, || {
        s.drive_to(&anchor, &[], &mut NoControl)
            .map(|o| DriveResult::from(&o))
    })
    .map_err(|e| format!("drive_to: {}", e.code()))?;
    let d = format!(
        "{:?} {:.0} s {} waypoints",
        d.status, d.elapsed_s, d.waypoints_sent
    );
    let x = timed(&mut spent.ground_s, || {
        rt.block_on(s.ground(&q.target, client))
            .map(|o| GroundResult::from(&o))
    })
    .map_err(|e| format!("ground {}: {}", q.target, e.code()))?;
    let candidates = believed(s, measured_handles(&x, &q.target));
    // The anchor's record may have merged into another since: ground Y again from here.
    let anchor = ground_anchor(s, rt, client, q, &candidates, spent).unwrap_or(anchor);
    let mut n = s
        .comparative(&candidates, &anchor, Extreme::Nearest)
        .map(|o| ComparativeResult::from(&o))
        .map_err(|e| format!("nearest: {}", e.code()))?;
    if n.distance_m > LOOK_AGAIN_M {
        // The nearest X is far from the Y: more of them may stand round it, out of this view.
        // Explore once (it stops at the first new X or Y) and ask again.
        timed(&mut spent.explore_s, || {
            s.explore(&[], &mut NoControl)
                .map(|o| ExploreResult::from(&o))
        })
        .map_err(|e| format!("explore: {}", e.code()))?;
        *explore_calls += 1;
        let x = timed(&mut spent.ground_s, || {
            rt.block_on(s.ground(&q.target, client))
                .map(|o| GroundResult::from(&o))
        })
        .map_err(|e| format!("ground {}: {}", q.target, e.code()))?;
        let mut again = believed(s, measured_handles(&x, &q.target));
        let anchor_now = ground_anchor(s, rt, client, q, &again, spent).unwrap_or(anchor.clone());
        n = s
            .comparative(&again, &anchor_now, Extreme::Nearest)
            .map(|o| ComparativeResult::from(&o))
            .map_err(|e| format!("nearest: {}", e.code()))?;
        if n.distance_m > LOOK_AGAIN_M {
            // Still none near it: one small enough to sit under the detector's floor may stand
            // in view. verify_present re-checks the recent frames at a lowered floor.
            let v = s
                .verify_present(&q.target)
                .map(|o| VerifyResult::from(&o))
                .map_err(|e| format!("verify_present: {}", e.code()))?;
            if let (true, true, Some(h)) = (v.found, v.measured, v.handle) {
                // A re-check's box comes from one far view; from close by the perception process
                // measures it again at the lowered floor.
                timed(&mut spent.drive_s, || s.drive_to(&h, &[], &mut NoControl))
                    .map_err(|e| format!("drive_to: {}", e.code()))?;
                let x = timed(&mut spent.ground_s, || {
                    rt.block_on(s.ground(&q.target, client))
                        .map(|o| GroundResult::from(&o))
                })
                .map_err(|e| format!("ground {}: {}", q.target, e.code()))?;
                again = believed(s, measured_handles(&x, &q.target));
                if !again.contains(&h) {
                    again.push(h);
                }
                n = s
                    .comparative(&again, &anchor_now, Extreme::Nearest)
                    .map(|o| ComparativeResult::from(&o))
                    .map_err(|e| format!("nearest: {}", e.code()))?;
            }
        }
    }
    let p = s
        .publish_object(&n.handle)
        .map(|o| PublishResult::from(&o))
        .map_err(|e| format!("publish: {}", e.code()))?;
    let b = p.bbox.as_ref().ok_or("no box published")?;
    let published = box_of(b);
    let (true_anchor, answer) = truth(scene, q);
    let anchor_box = s.world().graph.resolve(&anchor).ok().and_then(|r| r.bbox);
    let ranking: Vec<String> = n
        .ranking
        .iter()
        .map(|r| {
            let rec = s.world().graph.resolve(&r.handle).ok();
            let c = rec.and_then(|x| x.bbox).map(|b| b.centre);
            format!(
                "{} {:?} {:?} x{} at ({:.2}, {:.2}) {:.2} m",
                r.handle,
                rec.map(|x| x.label.clone()).unwrap_or_default(),
                rec.map(|x| x.provenance.clone()),
                rec.map_or(0, |x| x.observations),
                c.map_or(f64::NAN, |c| c.x),
                c.map_or(f64::NAN, |c| c.y),
                r.distance_m
            )
        })
        .collect();
    eprintln!("  {}: ranking {}", q.question, ranking.join("; "));
    let detail = format!(
        "drive {}; {} candidates; published ({:.2}, {:.2}) vs answer ({:.2}, {:.2}); anchor {} {:?} at {} vs ({:.2}, {:.2})",
        d,
        candidates.len(),
        published.centre.x,
        published.centre.y,
        answer.centre.x,
        answer.centre.y,
        anchor,
        s.world()
            .graph
            .resolve(&anchor)
            .map(|r| r.label.clone())
            .unwrap_or_default(),
        anchor_box.map_or("-".to_string(), |a| format!(
            "({:.2}, {:.2}) IoU {:.2}",
            a.centre.x,
            a.centre.y,
            iou_3d(&a, &true_anchor)
        )),
        true_anchor.centre.x,
        true_anchor.centre.y,
    );
    Ok((iou_3d(&published, &answer), detail))
}

/// One scene's robot answering its questions in turn.
fn run_scene<'a>(
    name: &str,
    questions: &[&'a Question],
    rt: &tokio::runtime::Runtime,
) -> Vec<(&'a Question, Outcome)> {
    let scene_wall = Instant::now();
    let scene = fixture(name);
    let mut config = Config::from_env();
    config.output.attach_images = false;
    let vlm = SimVlm::start(
        scene.clone(),
        VlmParams {
            face_fov_rad: config.faces.fov_rad,
            seed: 3,
            ..VlmParams::default()
        },
    )
    .expect("sim VLM");
    let client = VlmClient::new(config.vlm.client_config(&vlm.base_url())).expect("client");
    let model = controller_model(&config.motion);
    let mut s = SimSession::new(3)
        .build(scene.clone(), config, model)
        .expect("session");
    let mut spent = Spent::default();
    let mut out = Vec::new();
    for &q in questions {
        let t0 = s.now_ns();
        let mut calls = 0;
        let r = ask(&mut s, rt, &client, &scene, q, &mut calls, &mut spent);
        let platform_s = (s.now_ns() - t0) as f64 / 1e9;
        let (iou, why) = match r {
            Ok((iou, d)) => (Some(iou), d),
            Err(e) => (None, e),
        };
        out.push((
            q,
            Outcome {
                iou,
                why,
                explore_calls: calls,
                platform_s,
            },
        ));
    }
    eprintln!(
        "{name}: {:.1} s wall (ground {:.1}, explore {:.1}, drive_to {:.1}), {:.0} s platform time",
        scene_wall.elapsed().as_secs_f64(),
        spent.ground_s,
        spent.explore_s,
        spent.drive_s,
        s.now_ns() as f64 / 1e9
    );
    out
}

#[test]
fn find_the_x_closest_to_the_y_clears_iou_point_one_in_most_questions() {
    let wall = Instant::now();
    let text = std::fs::read_to_string(format!(
        "{}/fixtures/questions/closest.json",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("questions file");
    let qs: Questions = serde_json::from_str(&text).expect("questions parse");
    assert!(qs.questions.len() >= 20);
    let mut by_scene: BTreeMap<String, Vec<&Question>> = BTreeMap::new();
    for q in &qs.questions {
        by_scene.entry(q.scene.clone()).or_default().push(q);
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    // QUESTIONS_SCENES=a,b runs only those scenes (for looking at a few; the assertion still runs).
    let only: Option<Vec<String>> = std::env::var("QUESTIONS_SCENES")
        .ok()
        .map(|v| v.split(',').map(str::to_string).collect());
    // Scenes with the most questions first (popped from the end), so the two threads end together.
    let mut scenes: Vec<(String, Vec<&Question>)> = by_scene
        .into_iter()
        .filter(|(name, _)| only.as_ref().is_none_or(|o| o.contains(name)))
        .collect();
    scenes.sort_by_key(|(name, qs)| (qs.len(), std::cmp::Reverse(name.clone())));
    let queue = std::sync::Mutex::new(scenes);
    // Scenes are independent robots: two at a time, one a core (CI's two cores; cargo runs test
    // binaries one after another). Each scene's run is deterministic whichever thread takes it.
    let done: std::sync::Mutex<BTreeMap<String, Vec<(&Question, Outcome)>>> =
        std::sync::Mutex::new(BTreeMap::new());
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let next = queue.lock().expect("queue").pop();
                    let Some((name, questions)) = next else {
                        break;
                    };
                    let out = run_scene(&name, &questions, &rt);
                    done.lock().expect("results").insert(name, out);
                }
            });
        }
    });
    let outcomes: Vec<(String, &Question, Outcome)> = done
        .into_inner()
        .expect("results")
        .into_iter()
        .flat_map(|(name, v)| v.into_iter().map(move |(q, o)| (name.clone(), q, o)))
        .collect();
    let mut hits = 0;
    for (name, q, o) in &outcomes {
        let verdict = match o.iou {
            Some(iou) if iou >= 0.1 => {
                hits += 1;
                format!("IoU {iou:.3} hit")
            }
            Some(iou) => format!("IoU {iou:.3} miss"),
            None => "no answer".to_string(),
        };
        eprintln!(
            "{name}: {}: {verdict} ({} explore calls, {:.0} s platform): {}",
            q.question, o.explore_calls, o.platform_s, o.why
        );
    }
    let asked = outcomes.len();
    let rate = hits as f64 / asked as f64;
    eprintln!(
        "closest-to questions: {hits}/{asked} clear IoU 0.1 ({:.0}%; the paper's full loop: 22%); {:.1} s wall",
        100.0 * rate,
        wall.elapsed().as_secs_f64()
    );
    // The target is 60% (the paper's full loop: 22%); this build measures 14/22 (64%) and
    // the floor guards it. The run is deterministic, but which frames the perception process sees
    // follows the drives, so a change to the controller model moves a question or two either way
    // (the default model without the turn from rest: 15). Misses (see the per-question lines): a
    // "lamp" question whose nearest lamp-like object is a wall lamp the detector calls "lamp"; a
    // "table lamp" whose nearest is a desk lamp; near ties (a chair 0.06 m nearer the trash can
    // than the one published; an office chair 0.06 m nearer the water cooler, in the meeting room
    // the drives never see well, as are the chairs by the vending machine); a "floor lamp"
    // recorded as "lamp" and taken for the table lamp; anchors the detector rarely admits
    // (credenza, printer stand).
    assert!(
        hits >= 14,
        "{hits}/{asked} clear IoU 0.1 (target 60%, floor 14/22)"
    );
}
