//! `embodied-nav-mcp eval` through the real binary: `eval report` over episode files, `eval merge`
//! of shard folders, the refusals of the command line, and the smoke corpus run end to end by the
//! scripted agent on two arms, twice with the same seed: the reports must be byte-identical. The full
//! corpus is the README's command (`eval --corpus fixtures/corpus ...`), too long for CI.

use std::path::{Path, PathBuf};
use std::process::Command;

use embodied_nav_mcp::eval::episode::{Answer, Ending, Episode};
use embodied_nav_mcp::eval::score::{NumericalScore, Score};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_embodied-nav-mcp"))
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("eval-it-{name}-{}", std::process::id()));
    std::fs::remove_dir_all(&d).ok();
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn numerical(question: &str, arm: &str, exact: bool) -> Episode {
    Episode {
        question: question.into(),
        scene: "builtin:flat".into(),
        arm: arm.into(),
        repeat: 0,
        seed: 1,
        calls: Vec::new(),
        answer: Answer {
            marker: None,
            count: Some(2),
        },
        trajectory: Vec::new(),
        waypoints: Vec::new(),
        settles: Vec::new(),
        platform_s: 30.0,
        matcher: None,
        ending: Ending::Agent,
        score: Score::Numerical(NumericalScore {
            answer: Some(2),
            truth: if exact { 2 } else { 3 },
            exact,
        }),
    }
}

fn put(dir: &Path, e: &Episode) {
    let d = dir.join("episodes");
    std::fs::create_dir_all(&d).unwrap();
    let key = format!("{}__{}__r{}", e.question, e.arm, e.repeat);
    std::fs::write(
        d.join(format!("{key}.json")),
        serde_json::to_vec_pretty(e).unwrap(),
    )
    .unwrap();
}

#[test]
fn report_rewrites_the_report_from_the_episodes_there() {
    let out = scratch("report");
    put(&out, &numerical("c-0", "full", true));
    put(&out, &numerical("c-1", "full", false));
    let r = bin()
        .args(["eval", "report", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| full | 2 | 1 | 50.0% |"), "{md}");
    let csv = std::fs::read_to_string(out.join("episodes.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3);
    let png = std::fs::read(out.join("summary.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
    // A second run over the same episodes writes the same bytes.
    let again = bin()
        .args(["eval", "report", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(again.status.success());
    assert_eq!(std::fs::read_to_string(out.join("report.md")).unwrap(), md);
    std::fs::remove_dir_all(&out).ok();
}

#[test]
fn merge_joins_shards_and_refuses_a_conflicting_episode() {
    let (a, b, out) = (scratch("shard1"), scratch("shard2"), scratch("merged"));
    put(&a, &numerical("c-0", "full", true));
    put(&b, &numerical("c-0", "no_platform_model", false));
    let r = bin()
        .args(["eval", "merge", "--out"])
        .arg(&out)
        .arg(&a)
        .arg(&b)
        .output()
        .unwrap();
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("arms: full, no_platform_model"), "{md}");
    assert!(
        md.contains("| no_platform_model | numerical | 1 | 0 | 1 | 0 |"),
        "{md}"
    );
    // The same episode with another score in a third shard: refused.
    let c = scratch("shard3");
    put(&c, &numerical("c-0", "full", false));
    let r = bin()
        .args(["eval", "merge", "--out"])
        .arg(&out)
        .arg(&c)
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("differs"));
    for d in [a, b, c, out] {
        std::fs::remove_dir_all(&d).ok();
    }
}

#[test]
fn an_unknown_arm_or_agent_is_refused_with_the_known_ones() {
    let out = scratch("refusals");
    let r = bin()
        .args([
            "eval",
            "--corpus",
            "fixtures",
            "--arms",
            "full,no_lidar",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("no_lidar") && err.contains("no_platform_model"),
        "{err}"
    );
    let r = bin()
        .args(["eval", "--corpus", "fixtures", "--agent", "oracle", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("scripted"));
    let r = bin()
        .args(["eval", "--corpus", "fixtures", "--shard", "3/2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!r.status.success());
    assert!(String::from_utf8_lossy(&r.stderr).contains("K/N"));
    std::fs::remove_dir_all(&out).ok();
}

fn smoke_run(out: &Path) -> String {
    let corpus = format!("{}/fixtures/corpus-smoke", env!("CARGO_MANIFEST_DIR"));
    let status = bin()
        .args([
            "eval",
            "--corpus",
            &corpus,
            "--arms",
            "full,no_platform_model",
        ])
        .args(["--seed", "7", "--jobs", "2", "--out"])
        .arg(out)
        .status()
        .unwrap();
    assert!(status.success(), "eval exited with {status}");
    std::fs::read_to_string(out.join("report.md")).unwrap()
}

#[test]
fn the_smoke_corpus_runs_end_to_end_and_reruns_byte_identical() {
    let (a, b) = (scratch("smoke-a"), scratch("smoke-b"));
    let first = smoke_run(&a);
    // Every episode ran to its end: three questions, two arms, none a runner failure.
    let episodes: Vec<Episode> = std::fs::read_dir(a.join("episodes"))
        .unwrap()
        .map(|e| {
            serde_json::from_str(&std::fs::read_to_string(e.unwrap().path()).unwrap()).unwrap()
        })
        .collect();
    assert_eq!(episodes.len(), 6);
    for e in &episodes {
        assert!(
            !matches!(&e.ending, Ending::GaveUp { reason } if reason.starts_with("runner")),
            "{}: {:?}",
            e.question,
            e.ending
        );
        assert!(!e.calls.is_empty(), "{}: no tool calls", e.question);
        assert!(
            !e.trajectory.is_empty(),
            "{}: no trajectory from the trace",
            e.question
        );
    }
    // The object-reference and numerical episodes ended by publishing an answer.
    for e in episodes.iter().filter(|e| e.question != "flat-1") {
        assert_eq!(
            e.calls.last().map(|c| c.tool.as_str()),
            Some("publish"),
            "{}",
            e.question
        );
    }
    assert!(a.join("episodes.csv").is_file() && a.join("summary.png").is_file());
    assert!(a.join("png/flat-2__full__r0.png").is_file());
    // Same corpus, arms and seed: the same report, byte for byte.
    let second = smoke_run(&b);
    assert_eq!(
        first, second,
        "two runs with one seed must report identically"
    );
    assert_eq!(
        std::fs::read(a.join("episodes.csv")).unwrap(),
        std::fs::read(b.join("episodes.csv")).unwrap()
    );
    // A rerun into a finished folder resumes: nothing left to run, the same report.
    assert_eq!(smoke_run(&a), first);
}

/// "Find the armchair closest to the tv remote" (the committed corpus's `living_room-4`): the
/// remote is a 0.18 m box on the floor that the VLM misses from everywhere the explores go, so
/// the agent looks for it from beside the armchairs, finds it there, and publishes the armchair
/// nearest it. Before, it gave up on the remote ("nothing resolved") and published no hit.
#[test]
fn a_small_anchor_missed_from_afar_is_looked_for_beside_the_referents() {
    let dir = scratch("look-near");
    let corpus = dir.join("corpus");
    std::fs::create_dir_all(&corpus).unwrap();
    let source = format!(
        "{}/fixtures/corpus/living_room.json",
        env!("CARGO_MANIFEST_DIR")
    );
    let mut scene: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(source).unwrap()).unwrap();
    let questions = scene["questions"].as_array_mut().unwrap();
    questions.retain(|q| q["id"] == "living_room-4");
    assert_eq!(questions.len(), 1);
    std::fs::write(
        corpus.join("living_room.json"),
        serde_json::to_string(&scene).unwrap(),
    )
    .unwrap();
    let out = dir.join("out");
    let status = bin()
        .args(["eval", "--corpus"])
        .arg(&corpus)
        .args([
            "--arms", "full", "--seed", "0", "--jobs", "1", "--no-png", "--out",
        ])
        .arg(&out)
        .status()
        .unwrap();
    assert!(status.success(), "eval exited with {status}");
    let episode: Episode = serde_json::from_str(
        &std::fs::read_to_string(out.join("episodes/living_room-4__full__r0.json")).unwrap(),
    )
    .unwrap();
    let calls: Vec<String> = episode
        .calls
        .iter()
        .map(|c| format!("{} {}", c.tool, c.arguments))
        .collect();
    let Score::ObjectReference(score) = &episode.score else {
        panic!("not an object-reference score: {:?}", episode.score);
    };
    assert!(score.hit, "{score:?}\n{calls:#?}");
    // The look beside an armchair: a drive_to, then the remote grounded again from there.
    let last_remote = calls
        .iter()
        .rposition(|c| c.starts_with("ground") && c.contains("tv remote"))
        .unwrap();
    assert!(
        calls[..last_remote]
            .last()
            .is_some_and(|c| c.starts_with("drive_to")),
        "{calls:#?}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
