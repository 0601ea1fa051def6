//! The scripted agent as a real MCP client of `serve --sim` on the flat, on hand-built plans (the
//! parser has its own suite): each kind of question ends with the answer the scene's truth gives.

use embodied_nav_mcp::eval::agent::plan::{Action, Clause, Plan, RefExpr, Relation};
use embodied_nav_mcp::eval::agent::scripted::{ScriptedParams, run_plan};
use embodied_nav_mcp::eval::agent::session::{AgentOptions, AgentSession};
use embodied_nav_mcp::eval::corpus::QuestionKind;
use embodied_nav_mcp::eval::episode::Ending;
use embodied_nav_mcp::eval::score::ScoreParams;
use embodied_nav_mcp::eval::score::reference;
use embodied_nav_mcp::sim::scene_io::load_scene;

use crate::common::{fixture, runtime, serve_sim};

fn np(phrase: &str, head: &str) -> RefExpr {
    RefExpr {
        phrase: phrase.into(),
        head: head.into(),
        attributes: vec![],
        relations: vec![],
        plural: false,
    }
}

fn with(mut e: RefExpr, r: Relation) -> RefExpr {
    e.relations.push(r);
    e
}

fn tools(s: &AgentSession) -> Vec<&str> {
    s.calls.iter().map(|c| c.tool.as_str()).collect()
}

/// The same phrase is never grounded twice without a motion call between (the answer from the
/// same image is the one already had).
fn no_ground_repeated_at_rest(s: &AgentSession) {
    let mut since_motion: Vec<&str> = Vec::new();
    for c in &s.calls {
        match c.tool.as_str() {
            "drive_to" | "explore" | "orbit" => since_motion.clear(),
            "ground" => {
                let phrase = c.arguments["phrase"].as_str().unwrap_or_default();
                assert!(
                    !since_motion.contains(&phrase),
                    "{phrase:?} grounded twice at rest: {:?}",
                    tools(s)
                );
                since_motion.push(phrase);
            }
            _ => {}
        }
    }
}

/// "Avoid the X and stop at the Y".
fn avoid_and_stop_at(avoid: RefExpr, stop: RefExpr) -> Plan {
    Plan {
        kind: QuestionKind::InstructionFollowing,
        clauses: vec![
            Clause {
                action: Action::AvoidNear,
                objects: vec![avoid],
            },
            Clause {
                action: Action::StopAt,
                objects: vec![stop],
            },
        ],
    }
}

/// "How many <plural> are near the <anchor>?"
fn count_near(plural: &str, head: &str, anchor: &str) -> Plan {
    let mut counted = with(
        np(plural, head),
        Relation::Near {
            anchor: np(anchor, anchor),
        },
    );
    counted.plural = true;
    Plan {
        kind: QuestionKind::Numerical,
        clauses: vec![Clause {
            action: Action::Count,
            objects: vec![counted],
        }],
    }
}

fn find(target: RefExpr) -> Plan {
    Plan {
        kind: QuestionKind::ObjectReference,
        clauses: vec![Clause {
            action: Action::Find,
            objects: vec![target],
        }],
    }
}

#[test]
fn the_painting_closest_to_the_white_cup_is_found_and_published() {
    let rt = runtime();
    let scene = load_scene(std::path::Path::new(&fixture("flat.json"))).unwrap();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let mut cup = np("white cup", "cup");
        cup.attributes = vec!["white".into()];
        let plan = find(with(
            np("painting", "painting"),
            Relation::Closest { anchor: cup },
        ));
        let out = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        no_ground_repeated_at_rest(&s);
        assert_eq!(out.ending, Ending::Agent, "calls {:?}", tools(&s));
        // Object 36 is the painting over the sofa, nearest the white cup (19) on the coffee table.
        let score = reference::score(36, &scene, out.answer.marker, &ScoreParams::default());
        assert!(score.hit, "{score:?} calls {:?}", tools(&s));
        assert_eq!(tools(&s).last(), Some(&"publish"));
        s.server.shutdown().await.unwrap();
    });
}

/// "The cup on the dining table": from the spawn the dining table's box is measured on the chairs
/// in front of it, so no cup meets "on" strictly; the agent drives to the anchor, looks again, and
/// answers the candidate nearest to meeting the relation. It must end by publishing a cup.
#[test]
fn a_relation_no_box_meets_still_ends_with_an_answer() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let plan = find(with(
            np("cup", "cup"),
            Relation::On {
                anchor: np("dining table", "dining table"),
            },
        ));
        let out = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        no_ground_repeated_at_rest(&s);
        assert_eq!(out.ending, Ending::Agent, "calls {:?}", tools(&s));
        assert!(out.answer.marker.is_some(), "calls {:?}", tools(&s));
        assert!(tools(&s).contains(&"drive_to"), "{:?}", tools(&s));
        assert_eq!(tools(&s).last(), Some(&"publish"));
        s.server.shutdown().await.unwrap();
    });
}

#[test]
fn chairs_near_the_dining_table_are_counted() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let plan = count_near("chairs", "chair", "dining table");
        let out = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        no_ground_repeated_at_rest(&s);
        assert_eq!(out.ending, Ending::Agent, "calls {:?}", tools(&s));
        // Chairs 30 to 33 stand round the dining table; 51 (the red one) is 2 m away by the bed.
        assert_eq!(out.answer.count, Some(4), "calls {:?}", s.calls);
        s.server.shutdown().await.unwrap();
    });
}

/// "How many chairs are near the wardrobe?": none is (the red chair, the nearest, stands 1.5 m
/// off). Nothing near the anchor taken makes the agent doubt it: it looks once more (an explore
/// after the orbit) for another wardrobe with chairs round it, finds none, and answers zero,
/// which is an answer, where giving up is none.
#[test]
fn a_count_that_finds_nothing_looks_again_and_answers_zero() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let plan = count_near("chairs", "chair", "wardrobe");
        let out = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        no_ground_repeated_at_rest(&s);
        let called = tools(&s);
        assert_eq!(out.ending, Ending::Agent, "calls {called:?}");
        assert_eq!(out.answer.count, Some(0), "calls {:?}", s.calls);
        assert_eq!(called.last(), Some(&"publish"));
        let orbit = called.iter().position(|t| *t == "orbit");
        assert!(
            orbit.is_some_and(|o| called[o..].contains(&"explore")),
            "no second look after the orbit: {called:?}"
        );
        s.server.shutdown().await.unwrap();
    });
}

/// "Avoid the unicorn and stop at the coffee table": the object to avoid is in no scene. The
/// agent grounds it from where it stands, but spends no explore on it: the question's budget goes
/// to the destination (in view from the spawn), which it drives to.
#[test]
fn an_object_only_to_avoid_costs_no_explore() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let plan = avoid_and_stop_at(np("unicorn", "unicorn"), np("coffee table", "coffee table"));
        let out = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        assert_eq!(out.ending, Ending::Agent, "calls {:?}", s.calls);
        let unicorn_grounds = s
            .calls
            .iter()
            .filter(|c| c.tool == "ground" && c.arguments["phrase"] == "unicorn")
            .count();
        assert!(unicorn_grounds >= 1, "calls {:?}", s.calls);
        assert!(!tools(&s).contains(&"explore"), "calls {:?}", s.calls);
        assert_eq!(tools(&s).last(), Some(&"drive_to"), "calls {:?}", s.calls);
        s.server.shutdown().await.unwrap();
    });
}

/// "Find the unicorn": nothing grounds it, so before the first explore the agent passes its
/// class to `verify_present` (which places it in the detector's vocabulary, so that exploring can
/// record it), once for the episode however many explores follow; then it gives up.
#[test]
fn a_phrase_that_grounds_nothing_is_verified_once_before_exploring() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let out = run_plan(
            &mut s,
            &find(np("unicorn", "unicorn")),
            &ScriptedParams::default(),
        )
        .await;
        no_ground_repeated_at_rest(&s);
        assert!(
            matches!(out.ending, Ending::GaveUp { .. }),
            "{:?}",
            out.ending
        );
        let t = tools(&s);
        assert_eq!(&t[..3], ["ground", "verify_present", "explore"], "{t:?}");
        assert_eq!(
            t.iter().filter(|t| **t == "verify_present").count(),
            1,
            "{t:?}"
        );
        assert_eq!(s.calls[1].arguments["phrase"], "unicorn");
        assert!(t.iter().filter(|t| **t == "explore").count() >= 2, "{t:?}");
        s.server.shutdown().await.unwrap();
    });
}

/// "Find the unicorn" with ten explores allowed for it: once an explore reports that nothing
/// unseen is left within reach (a coverage plateau, the robot unmoved), no more are sent, and the
/// agent gives up with budget to spare instead of spending it on explores that cannot move.
#[test]
fn explores_stop_once_nothing_is_left_to_see() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let params = ScriptedParams {
            explores_per_phrase: 10,
            ..ScriptedParams::default()
        };
        let out = run_plan(&mut s, &find(np("unicorn", "unicorn")), &params).await;
        no_ground_repeated_at_rest(&s);
        assert!(
            matches!(out.ending, Ending::GaveUp { .. }),
            "{:?} {:?}",
            out.ending,
            tools(&s)
        );
        let explores = tools(&s).iter().filter(|t| **t == "explore").count();
        assert!((2..10).contains(&explores), "{:?}", tools(&s));
        s.server.shutdown().await.unwrap();
    });
}

/// "Avoid the chair and stop at the coffee table": several chairs are in view from the spawn and
/// the phrase does not say which; the drive keeps away from every one the phrase grounded to.
#[test]
fn an_ambiguous_keep_out_avoids_every_candidate() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "30"]).await;
        let mut s = AgentSession::new(server, AgentOptions::default());
        let plan = avoid_and_stop_at(np("chair", "chair"), np("coffee table", "coffee table"));
        let out = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        no_ground_repeated_at_rest(&s);
        assert_eq!(out.ending, Ending::Agent, "calls {:?}", s.calls);
        let drive = s.calls.iter().find(|c| c.tool == "drive_to").unwrap();
        let avoided = drive.arguments["avoid"].as_array().unwrap().len();
        assert!(
            avoided >= 2,
            "avoid {:?}; calls {:?}",
            drive.arguments,
            s.calls
        );
        // Each chair once, and the destination never among them.
        let mut handles: Vec<&str> = drive.arguments["avoid"]
            .as_array()
            .unwrap()
            .iter()
            .map(|h| h.as_str().unwrap())
            .collect();
        assert!(!handles.contains(&drive.arguments["handle"].as_str().unwrap()));
        handles.sort_unstable();
        handles.dedup();
        assert_eq!(handles.len(), avoided);
        let chair_grounds = s
            .calls
            .iter()
            .filter(|c| c.tool == "ground" && c.arguments["phrase"] == "chair")
            .count();
        assert_eq!(chair_grounds, 1, "calls {:?}", s.calls);
        s.server.shutdown().await.unwrap();
    });
}

/// "The bed closest to the sofa": the flat has one bed. A comparative presupposes several of its
/// class, so with one candidate the agent explores once more and grounds again before ranking
/// (`explore_for_comparatives`): one explore more than without, and the answer is still the bed.
#[test]
fn a_comparative_with_one_candidate_looks_for_more() {
    let rt = runtime();
    let scene = load_scene(std::path::Path::new(&fixture("flat.json"))).unwrap();
    let bed = scene
        .objects
        .iter()
        .find(|o| o.label == "bed")
        .map(|o| o.id)
        .unwrap();
    let plan = find(with(
        np("bed", "bed"),
        Relation::Closest {
            anchor: np("sofa", "sofa"),
        },
    ));
    let explores = |widen: bool| {
        rt.block_on(async {
            let server = serve_sim("flat.json", &["--think-time", "30"]).await;
            let mut s = AgentSession::new(server, AgentOptions::default());
            let params = ScriptedParams {
                explore_for_comparatives: widen,
                ..ScriptedParams::default()
            };
            let out = run_plan(&mut s, &plan, &params).await;
            no_ground_repeated_at_rest(&s);
            assert_eq!(out.ending, Ending::Agent, "calls {:?}", tools(&s));
            let score = reference::score(bed, &scene, out.answer.marker, &ScoreParams::default());
            assert!(score.hit, "{score:?} calls {:?}", tools(&s));
            let n = tools(&s).iter().filter(|t| **t == "explore").count();
            s.server.shutdown().await.unwrap();
            n
        })
    };
    let (with_widen, without) = (explores(true), explores(false));
    assert_eq!(with_widen, without + 1);
}

#[test]
fn no_tools_never_sends_a_search_tool() {
    let rt = runtime();
    rt.block_on(async {
        let server = serve_sim("flat.json", &[]).await;
        let options = AgentOptions {
            no_tools: true,
            ..AgentOptions::default()
        };
        let mut s = AgentSession::new(server, options);
        // A wardrobe is out of view from the spawn: the agent would explore, but may not.
        let plan = Plan {
            kind: QuestionKind::ObjectReference,
            clauses: vec![Clause {
                action: Action::Find,
                objects: vec![np("wardrobe", "wardrobe")],
            }],
        };
        let _ = run_plan(&mut s, &plan, &ScriptedParams::default()).await;
        assert!(
            !tools(&s)
                .iter()
                .any(|t| ["explore", "expand_vocab", "verify_present"].contains(t)),
            "{:?}",
            tools(&s)
        );
        // And a direct attempt is refused by the session without reaching the server.
        let r = s.call("explore", serde_json::json!({})).await.unwrap();
        assert_eq!(r.is_error, Some(true));
        let code = r.structured_content.as_ref().unwrap()["code"].clone();
        assert_eq!(code, "arm_forbids");
        s.server.shutdown().await.unwrap();
    });
}
