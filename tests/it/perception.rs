//! The perception process end to end in the simulator: the robot tours a fixture scene's main room
//! while the palette detector, the mask lift and fusion build the object graph at 2 Hz; the graph
//! is scored against the scene's ground truth (issue #5, "Done when"):
//! - of the objects the default vocabulary admits that cover >= 200 px in >= 3 processed frames,
//!   at least 90% have exactly one record (a record whose footprint also holds the centre of a
//!   second object of the class, a row of chairs fused into one, counts for neither: issue #17);
//! - duplicates are < 5% of records;
//! - the median 3D IoU with ground truth is > 0.5 for those objects larger than 0.3 m;
//! - objects outside the vocabulary are counted separately.
//!
//! Plus the vocabulary tests: an out-of-prior class is recorded during a drive only after
//! `expand_vocab`, and `verify_present` recovers a small object the default floor missed.
//!
//! CI runs two scenes; `PERCEPTION_SCENES=all cargo test --release --test it perception:: -- --nocapture`
//! runs every fixture, the two-level home of issue #17 included.

use std::collections::BTreeMap;

use embodied_nav_mcp::config::Config;
use embodied_nav_mcp::contract::SharedMatcher;
use embodied_nav_mcp::geometry::{OrientedBox, Vec3, iou_3d};
use embodied_nav_mcp::mcp::results::{GroundResult, VerifyResult};
use embodied_nav_mcp::sim::detector::PaletteDetectorParams;
use embodied_nav_mcp::sim::scene::Scene;

use crate::support::graph_score::{Score, Seen, matcher, perception_session, score};
use crate::support::tour::{drive, fixture, tour};

/// A scene by name: `fixtures/scenes/NAME.json` when it exists, else the object list
/// `fixtures/scenes/NAME/object_list.txt` imported through the library (the two-level home of
/// issue #17 before its scene file is committed). The one place the test imports a list.
fn scene_named(name: &str) -> Scene {
    let dir = format!("{}/fixtures/scenes", env!("CARGO_MANIFEST_DIR"));
    if std::path::Path::new(&format!("{dir}/{name}.json")).exists() {
        return fixture(name);
    }
    let list = format!("{dir}/{name}/object_list.txt");
    let text = std::fs::read_to_string(&list).unwrap_or_else(|e| panic!("{list}: {e}"));
    embodied_nav_mcp::sim::import::import_object_list(&text, None, name)
        .unwrap_or_else(|e| panic!("{list} imports: {e}"))
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() { 0.0 } else { v[v.len() / 2] }
}

#[test]
fn the_graph_holds_one_record_per_object_with_tight_boxes() {
    let all = std::env::var("PERCEPTION_SCENES").is_ok_and(|v| v == "all");
    let scenes: Vec<&str> = if all {
        vec![
            "living_room",
            "living_room_2",
            "flat",
            "studio",
            "office",
            "hotel_room",
            "apartment",
            "two_level",
        ]
    } else {
        match std::env::var("PERCEPTION_SCENES") {
            Ok(one) if !one.is_empty() => vec![Box::leak(one.into_boxed_str()) as &str],
            _ => vec!["living_room", "office"],
        }
    };
    let mut total = Score::default();
    for name in scenes {
        let scene = scene_named(name);
        let (mut s, seen) = perception_session(
            &scene,
            Config::default(),
            PaletteDetectorParams::default(),
            7,
        );
        let stops = tour(&scene, 4.0, 6);
        drive(&mut s, &stops);
        let seen = seen.lock().unwrap_or_else(|p| p.into_inner());
        let mut sc = score(&s, &scene, &seen);
        let stats = s.perception().map(|p| p.stats).unwrap_or_default();
        eprintln!(
            "{name}: eligible {} exactly-one {} ({:.0}%), merged {}, records {} duplicates {} ({:.1}%), median IoU {:.3} over {}, outside vocab {}, unassigned records {}; {:?}",
            sc.eligible,
            sc.exactly_one,
            100.0 * sc.exactly_one as f64 / sc.eligible.max(1) as f64,
            sc.merged,
            sc.records,
            sc.duplicates,
            100.0 * sc.duplicates as f64 / sc.records.max(1) as f64,
            median(&mut sc.ious),
            sc.ious.len(),
            sc.outside_vocab,
            sc.unassigned_records,
            stats
        );
        total.eligible += sc.eligible;
        total.exactly_one += sc.exactly_one;
        total.merged += sc.merged;
        total.records += sc.records;
        total.duplicates += sc.duplicates;
        total.ious.extend(sc.ious);
        total.outside_vocab += sc.outside_vocab;
    }
    let one = total.exactly_one as f64 / total.eligible.max(1) as f64;
    let dup = total.duplicates as f64 / total.records.max(1) as f64;
    let iou = median(&mut total.ious);
    eprintln!(
        "overall: {} eligible, exactly one {:.1}%, merged with a neighbour {}, duplicates {:.1}% of {} records, median IoU {:.3} over {}, outside vocabulary {}",
        total.eligible,
        100.0 * one,
        total.merged,
        100.0 * dup,
        total.records,
        iou,
        total.ious.len(),
        total.outside_vocab
    );
    assert!(
        total.eligible >= 20,
        "too few eligible objects to judge: {}",
        total.eligible
    );
    // The targets: 90% exactly one, < 5% duplicates, median IoU > 0.5. With boxes fitted
    // between trimmed quantiles of the support (yaw by edge closeness), the camera-visibility
    // filter, prior-capped completion, label votes and fragments joined, the build measured
    // 85.5% / 3.9% / 0.589 with MiniLM; flat classes keeping their floor returns (the rug), the
    // fragment join asking for a shared height (a TV on its cabinet) and updates held to the
    // class's size and depth (desks pushed together) make it 93.5% / 2.5% / 0.593 (all seven
    // fixtures: 92.4% / 4.3% / 0.596, hence the floor). Issue #17 (one face's detections fused
    // jointly, chairs held to their plan length, a detection overlapping the pass's winner joining
    // it): all eight scenes with two_level 92.2% / 1.2% / 0.593 (two_level 81% with two merged
    // rows before, 92% and none after; the seven older scenes unchanged). The misses
    // left: a ceiling light and a chair the lidar never returns from, and a remote with fewer
    // than the paper's 10 returns in any frame.
    assert!(
        one >= 0.92,
        "exactly one record for {:.1}% (target 90%, floor 92%)",
        100.0 * one
    );
    assert!(
        dup < 0.05,
        "duplicates {:.1}% of records (target < 5%)",
        100.0 * dup
    );
    assert!(
        iou > 0.55,
        "median IoU {iou:.3} (target > 0.5; measured 0.593, floor 0.55)"
    );
}

/// The out-of-prior classes of a scene: labels no prior class matches.
fn outside_prior(scene: &Scene, m: &SharedMatcher) -> Vec<String> {
    let prior = embodied_nav_mcp::perception::vocab::prior_classes();
    let mut out: Vec<String> = scene
        .objects
        .iter()
        .map(|o| o.label.clone())
        .filter(|l| m.best_match(l, &prior).is_none())
        .collect();
    out.sort();
    out.dedup();
    out
}

/// Objects of `label` the tour passed (>= 200 px in >= 3 processed frames) and that are not in view
/// in the last processed frame.
fn passed_out_of_view(scene: &Scene, seen: &Seen, label: &str) -> Vec<u32> {
    let last = seen.frames.values().last().cloned().unwrap_or_default();
    scene
        .objects
        .iter()
        .filter(|o| o.label == label)
        .filter(|o| {
            let frames = seen
                .frames
                .values()
                .filter(|f| f.get(&o.id).is_some_and(|(a, _)| *a >= 200))
                .count();
            frames >= 3 && !last.contains_key(&o.id)
        })
        .map(|o| o.id)
        .collect()
}

#[test]
fn expand_vocab_before_a_drive_records_a_class_outside_the_prior() {
    use embodied_nav_mcp::perception::vlm_client::VlmClient;
    use embodied_nav_mcp::sim::vlm::{SimVlm, VlmParams};
    let scene = fixture("office");
    let config = Config::default();
    let m = matcher(&config);
    let outside = outside_prior(&scene, &m);
    assert!(
        !outside.is_empty(),
        "the office has classes outside the prior"
    );
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .expect("runtime");
    let vlm = SimVlm::start(
        scene.clone(),
        VlmParams {
            face_fov_rad: config.faces.fov_rad,
            ..VlmParams::default()
        },
    )
    .expect("sim VLM");
    let client = VlmClient::new(config.vlm.client_config(&vlm.base_url())).expect("client");
    let stops = tour(&scene, 6.0, 6);
    let mut found_any = 0;
    for expand in [false, true] {
        let (mut s, seen) =
            perception_session(&scene, config.clone(), PaletteDetectorParams::default(), 11);
        if expand {
            for x in &outside {
                let r = s.expand_vocab(x).expect("expand_vocab");
                assert!(
                    r.added.contains(x) || !r.already_present.is_empty(),
                    "{x}: {r:?}"
                );
            }
        }
        drive(&mut s, &stops);
        let seen = seen
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .frames
            .clone();
        let seen = Seen { frames: seen };
        for x in &outside {
            let passed = passed_out_of_view(&scene, &seen, x);
            if passed.is_empty() {
                continue;
            }
            let earlier: Vec<OrientedBox> = match runtime.block_on(s.ground(x, &client)) {
                // The boxes as the ground result reports them (rounded), as a client reads them.
                Ok(out) => GroundResult::from(&out)
                    .earlier_seen
                    .iter()
                    .filter_map(|e| e.bbox.as_ref())
                    .map(|b| {
                        OrientedBox::new(
                            Vec3::new(b.centre[0], b.centre[1], b.centre[2]),
                            Vec3::new(b.size[0], b.size[1], b.size[2]),
                            b.yaw_deg.to_radians(),
                        )
                    })
                    .collect(),
                Err(_) => Vec::new(),
            };
            let held = passed
                .iter()
                .filter(|id| {
                    let gt = scene
                        .objects
                        .iter()
                        .find(|o| o.id == **id)
                        .map(|o| o.bbox());
                    gt.is_some_and(|gt| {
                        earlier.iter().any(|b| {
                            iou_3d(b, &gt) > 0.0
                                || gt.grown_xy(0.3).contains(Vec3::new(
                                    b.centre.x,
                                    b.centre.y,
                                    gt.centre.z,
                                ))
                        })
                    })
                })
                .count();
            eprintln!(
                "expand_vocab {expand}: {x}: passed out of view {}, in earlier_seen {held} (of {} earlier-seen records)",
                passed.len(),
                earlier.len()
            );
            if expand {
                assert_eq!(held, passed.len(), "{x}: every passed {x} is held");
                found_any += held;
            } else {
                assert!(
                    earlier.is_empty(),
                    "{x}: without expand_vocab nothing of it is recorded"
                );
            }
        }
    }
    assert!(
        found_any > 0,
        "the tour passed some out-of-prior object out of view at the end"
    );
}

#[test]
fn verify_present_recovers_a_small_object_under_the_default_floor() {
    let scene = fixture("living_room");
    let config = Config::default();
    let (mut s, seen) = perception_session(&scene, config, PaletteDetectorParams::default(), 5);
    // Let a few ticks pass where the robot stands: the spawn's frames are the recent ones.
    let stops = tour(&scene, 2.0, 1);
    drive(&mut s, &stops);
    // A small object (class in the vocabulary) seen only under the admission floor: visible in the
    // recent frames at 30..110 px, never admitted, so the graph holds no record of it.
    let frames = seen
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .frames
        .clone();
    let recent: Vec<&BTreeMap<u32, (usize, Option<String>)>> =
        frames.values().rev().take(6).collect();
    let records: Vec<(String, OrientedBox)> = s
        .world()
        .graph
        .records()
        .filter_map(|r| r.bbox.map(|b| (r.label.clone(), b)))
        .collect();
    let here = s.world().pose().map(|(_, p)| p.xy()).unwrap_or_default();
    let mut candidates: Vec<(f64, u32, String, OrientedBox)> = Vec::new();
    for o in &scene.objects {
        let Some((area, Some(class))) = recent.iter().find_map(|f| f.get(&o.id).cloned()) else {
            continue;
        };
        let gt = o.bbox();
        let held = records.iter().any(|(l, b)| {
            l == &class
                && gt
                    .grown_xy(0.3)
                    .contains(Vec3::new(b.centre.x, b.centre.y, gt.centre.z))
        });
        if (40..110).contains(&area) && !held {
            candidates.push((gt.distance_xy(here), o.id, class, gt));
        }
    }
    candidates.sort_by(|a, b| a.0.total_cmp(&b.0));
    assert!(
        !candidates.is_empty(),
        "no small unrecorded object in the recent frames to verify"
    );
    let mut tried = Vec::new();
    let mut recovered = Vec::new();
    for (_, id, class, gt) in &candidates {
        if tried.contains(class) {
            continue;
        }
        tried.push(class.clone());
        let r = VerifyResult::from(&s.verify_present(class).expect("verify_present"));
        assert!(r.threshold < 0.4, "the class's floor is lowered: {r:?}");
        let got = r.observed.iter().any(|h| {
            s.world()
                .graph
                .resolve(h)
                .ok()
                .and_then(|rec| rec.bbox)
                .is_some_and(|b| {
                    gt.grown_xy(0.3)
                        .contains(Vec3::new(b.centre.x, b.centre.y, gt.centre.z))
                })
        });
        eprintln!(
            "verify_present({class}) for object {id}: found {} observed {:?}, recovered {got}",
            r.found, r.observed
        );
        if got {
            recovered.push(*id);
        }
    }
    assert!(
        !recovered.is_empty(),
        "verify_present recovered none of the small objects under the floor: {:?}",
        candidates
            .iter()
            .map(|c| (c.1, c.2.clone()))
            .collect::<Vec<_>>()
    );
}

/// Diagnostic: the records after the first frames from the spawn, against ground truth.
#[test]
#[ignore]
fn diagnose_single_view_boxes() {
    let scene = fixture(&std::env::var("PERCEPTION_SCENES").unwrap_or("office".into()));
    let (mut s, _seen) =
        perception_session(&scene, Config::default(), PaletteDetectorParams::exact(), 7);
    for _ in 0..10 {
        s.platform_mut().advance(100_000_000);
        s.sync();
    }
    for r in s.world().graph.records() {
        let Some(b) = r.bbox else { continue };
        let best = scene
            .objects
            .iter()
            .map(|o| (o, iou_3d(&b, &o.bbox())))
            .max_by(|a, b| a.1.total_cmp(&b.1));
        if let Some((o, iou)) = best {
            let g = o.bbox();
            eprintln!(
                "{} {}: rec c=({:.2},{:.2}) s=({:.2},{:.2},{:.2}) yaw {:.0} n={} | gt {} c=({:.2},{:.2}) s=({:.2},{:.2},{:.2}) yaw {:.0} iou {:.2}",
                r.handle,
                r.label,
                b.centre.x,
                b.centre.y,
                b.size.x,
                b.size.y,
                b.size.z,
                b.yaw_rad.to_degrees(),
                r.support.len(),
                o.label,
                g.centre.x,
                g.centre.y,
                g.size.x,
                g.size.y,
                g.size.z,
                g.yaw_rad.to_degrees(),
                iou
            );
        }
    }
}

/// Diagnostic: after the CI tour, each record's support against the ground-truth object it is
/// assigned to (the share of its points inside the true box), its IoU, and the IoU an oracle fit
/// to the inside points alone would reach; writes a top-down PNG to `PERCEPTION_PNG` when set.
#[test]
#[ignore]
fn diagnose_support() {
    use embodied_nav_mcp::geometry::fit_box;
    let name = std::env::var("PERCEPTION_SCENES").unwrap_or("office".into());
    let scene = fixture(&name);
    let (mut s, _seen) = perception_session(
        &scene,
        Config::default(),
        PaletteDetectorParams::default(),
        7,
    );
    let stops = tour(&scene, 4.0, 6);
    drive(&mut s, &stops);
    let mut rows = Vec::new();
    for r in s.world().graph.records() {
        let Some(b) = r.bbox else { continue };
        let Some((o, iou)) = scene
            .objects
            .iter()
            .map(|o| (o, iou_3d(&b, &o.bbox())))
            .max_by(|a, b| a.1.total_cmp(&b.1))
        else {
            continue;
        };
        let gt = o.bbox();
        let grown = {
            let mut g = gt.grown_xy(0.05);
            g.size.z += 0.1;
            g
        };
        let inside: Vec<Vec3> = r
            .support
            .iter()
            .copied()
            .filter(|p| grown.contains(*p))
            .collect();
        let oracle = if inside.len() >= 4 {
            iou_3d(&fit_box(&inside), &gt)
        } else {
            0.0
        };
        let raw = iou_3d(
            &embodied_nav_mcp::geometry::fit_box_trimmed(&r.support, 0.02, 50),
            &gt,
        );
        if std::env::var("PERCEPTION_OUTLIERS").is_ok() {
            let mut hist = BTreeMap::new();
            for p in r.support.iter().filter(|p| !grown.contains(**p)) {
                let d = gt.distance_xy(p.xy());
                let near = scene
                    .objects
                    .iter()
                    .filter(|q| q.id != o.id)
                    .map(|q| (q.bbox().grown_xy(0.05).contains(*p), q.label.clone()))
                    .find(|q| q.0)
                    .map(|q| q.1)
                    .unwrap_or("-".into());
                let zo = if p.z > gt.z_max() + 0.05 {
                    "above"
                } else if p.z < gt.z_min() - 0.05 {
                    "below"
                } else {
                    "level"
                };
                *hist.entry((((d * 10.0) as i64), zo, near)).or_insert(0) += 1;
            }
            eprintln!("   outside: {hist:?}");
        }
        eprintln!(
            "{} {:>12} -> gt {:>2} {:>12} n={:4} inside {:3.0}% iou {:.2} raw-fit {:.2} oracle {:.2} | rec s=({:.2},{:.2},{:.2}) gt s=({:.2},{:.2},{:.2})",
            r.handle,
            r.label,
            o.id,
            o.label,
            r.support.len(),
            100.0 * inside.len() as f64 / r.support.len().max(1) as f64,
            iou,
            raw,
            oracle,
            b.size.x,
            b.size.y,
            b.size.z,
            gt.size.x,
            gt.size.y,
            gt.size.z
        );
        rows.push((r.support.clone(), b, gt));
    }
    if let Ok(path) = std::env::var("PERCEPTION_PNG") {
        let (x0, y0, x1, y1) = scene.objects.iter().fold(
            (
                f64::INFINITY,
                f64::INFINITY,
                f64::NEG_INFINITY,
                f64::NEG_INFINITY,
            ),
            |a, o| {
                let c = o.bbox().centre;
                (a.0.min(c.x), a.1.min(c.y), a.2.max(c.x), a.3.max(c.y))
            },
        );
        let px_m = 100.0;
        let (w, h) = (
            ((x1 - x0 + 2.0) * px_m) as u32,
            ((y1 - y0 + 2.0) * px_m) as u32,
        );
        let mut img = image::RgbImage::from_pixel(w, h, image::Rgb([255, 255, 255]));
        let mut put = |p: embodied_nav_mcp::geometry::Vec2, c: [u8; 3]| {
            let u = ((p.x - x0 + 1.0) * px_m) as i64;
            let v = (h as f64 - (p.y - y0 + 1.0) * px_m) as i64;
            if u >= 0 && v >= 0 && (u as u32) < w && (v as u32) < h {
                img.put_pixel(u as u32, v as u32, image::Rgb(c));
            }
        };
        let outline =
            |b: &OrientedBox,
             c: [u8; 3],
             put: &mut dyn FnMut(embodied_nav_mcp::geometry::Vec2, [u8; 3])| {
                let k = b.corners_xy();
                for i in 0..4 {
                    let (a, e) = (k[i], k[(i + 1) % 4]);
                    for t in 0..200 {
                        put(a + (e - a) * (t as f64 / 200.0), c);
                    }
                }
            };
        for o in &scene.objects {
            outline(&o.bbox(), [0, 160, 0], &mut put);
        }
        for (support, b, _) in &rows {
            for p in support {
                put(p.xy(), [0, 0, 255]);
            }
            outline(b, [220, 0, 0], &mut put);
        }
        img.save(&path).expect("png written");
    }
}

/// Diagnostic: scan points inside each ground-truth object's box after the CI tour (does the lidar
/// see it at all?).
#[test]
#[ignore]
fn diagnose_returns() {
    let name = std::env::var("PERCEPTION_SCENES").unwrap_or("living_room".into());
    let scene = fixture(&name);
    let (mut s, _seen) = perception_session(
        &scene,
        Config::default(),
        PaletteDetectorParams::default(),
        7,
    );
    let stops = tour(&scene, 4.0, 6);
    drive(&mut s, &stops);
    let pts: Vec<[f32; 3]> = s.world().scan_map.points().copied().collect();
    for o in &scene.objects {
        let mut b = o.bbox().grown_xy(0.03);
        b.size.z += 0.06;
        let n = pts
            .iter()
            .filter(|p| b.contains(Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64)))
            .count();
        eprintln!("{} {}: {n} accumulated returns", o.id, o.label);
    }
}
