//! The evaluation corpus (issue #16, items 1 and 2): the committed `fixtures/corpus/` and
//! `fixtures/corpus-smoke/` load, regenerate byte for byte from their seed, and every truth holds
//! against its scene: an object-reference target is the only object its expression names, the
//! counted ids are exactly the objects the counting expression names, and each reference path
//! starts at the spawn, stays out of the keep-outs and meets its constraints in order (checked here
//! with the geometry's own definitions, not the generator's checker). The committed
//! `schemas/corpus.schema.json` is current (`UPDATE_SCHEMAS=1` rewrites it).

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

use embodied_nav_mcp::eval::corpus::generate::{
    DEFAULT_SCENES, DEFAULT_SEED, GenerateArgs, GenerateParams, INSTRUCTION_FORMS, NUMERICAL_FORMS,
    generate_scene, run,
};
use embodied_nav_mcp::eval::corpus::relations::resolve;
use embodied_nav_mcp::eval::corpus::{
    Constraint, CorpusScene, LoadedScene, QuestionKind, Truth, load_corpus,
};
use embodied_nav_mcp::geometry::{
    KeepOut, Segment2, Vec2, footprint_distance, footprint_gap_m, passage_segment,
};
use embodied_nav_mcp::sim::scene::Scene;

const TOLERANCE_M: f64 = 1.25;
const CORRIDOR_HALF_WIDTH_M: f64 = 0.5;
const NEAR_MARGIN_M: f64 = 1.0;

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn corpus_dir() -> PathBuf {
    repo().join("fixtures/corpus")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("corpus-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Every file under `dir`, relative path -> bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().to_string_lossy().into_owned();
                out.insert(rel, std::fs::read(&p).unwrap());
            }
        }
    }
    out
}

#[test]
fn committed_corpus_loads_with_the_challenge_mix() {
    let loaded = load_corpus(&corpus_dir()).unwrap();
    assert!(loaded.len() >= 15, "{} scenes", loaded.len());
    let builtins: BTreeSet<&str> = loaded
        .iter()
        .filter_map(LoadedScene::builtin_name)
        .collect();
    let want: BTreeSet<&str> = [
        "apartment",
        "flat",
        "hotel_room",
        "living_room",
        "living_room_2",
        "office",
        "studio",
        "two_level",
    ]
    .into();
    assert_eq!(builtins, want);
    let files: Vec<String> = loaded.iter().map(|l| l.corpus.scene.clone()).collect();
    assert!(
        files.contains(&"scenes/flat_object_list.json".to_string()),
        "{files:?}"
    );
    let procedural = files
        .iter()
        .filter(|f| f.starts_with("scenes/") && !f.contains("flat_object_list"))
        .count();
    assert!(procedural >= 7, "{files:?}");
    for l in &loaded {
        let kinds: Vec<QuestionKind> = l.corpus.questions.iter().map(|q| q.truth.kind()).collect();
        let count = |k| kinds.iter().filter(|x| **x == k).count();
        assert_eq!(
            (
                count(QuestionKind::InstructionFollowing),
                count(QuestionKind::ObjectReference),
                count(QuestionKind::Numerical)
            ),
            (2, 2, 1),
            "{}",
            l.file.display()
        );
        let stem = l.file.file_stem().unwrap().to_string_lossy().into_owned();
        for (n, q) in l.corpus.questions.iter().enumerate() {
            assert_eq!(q.id, format!("{stem}-{}", n + 1));
        }
        assert_eq!(l.corpus.source, "generated");
    }
    let total: usize = files_size(&corpus_dir());
    assert!(total < 3_000_000, "fixtures/corpus is {total} bytes");
    let smoke = load_corpus(&repo().join("fixtures/corpus-smoke")).unwrap();
    assert_eq!(smoke.len(), 1);
    let kinds: BTreeSet<QuestionKind> = smoke[0]
        .corpus
        .questions
        .iter()
        .map(|q| q.truth.kind())
        .collect();
    assert_eq!(smoke[0].corpus.questions.len(), 3);
    assert_eq!(kinds.len(), 3);
    assert_eq!(smoke[0].builtin_name(), Some("flat"));
}

fn files_size(dir: &Path) -> usize {
    files(dir).values().map(Vec::len).sum()
}

/// Every template the generator has shows up in the committed corpus (instruction and counting
/// forms all; the three reference forms the challenge names).
#[test]
fn the_corpus_uses_every_form() {
    let loaded = load_corpus(&corpus_dir()).unwrap();
    let forms: BTreeSet<String> = loaded
        .iter()
        .flat_map(|l| l.corpus.questions.iter().filter_map(|q| q.form.clone()))
        .collect();
    for f in INSTRUCTION_FORMS.iter().chain(NUMERICAL_FORMS).chain(&[
        "find_closest",
        "ref_between",
        "find_colour_on",
    ]) {
        assert!(forms.contains(*f), "no {f} question in {forms:?}");
    }
}

/// `UPDATE_CORPUS=1` writes the committed corpus instead of comparing with it (with
/// `EMBODIED_NAV_SHARED_SAMPLES` set, importing the sample list afresh).
#[test]
fn regenerating_gives_the_same_bytes() {
    let update = std::env::var_os("UPDATE_CORPUS").is_some();
    let out = if update {
        corpus_dir()
    } else {
        scratch("full")
    };
    let mut scenes: Vec<String> = DEFAULT_SCENES.iter().map(|s| s.to_string()).collect();
    // The imported list: from the committed scene JSON (the sample list lives outside the repo).
    for s in &mut scenes {
        if !s.contains(':') {
            let committed = corpus_dir().join(&*s);
            *s = match std::env::var_os("EMBODIED_NAV_SHARED_SAMPLES") {
                Some(d) if update => PathBuf::from(d).join("flat_object_list.txt"),
                _ => committed,
            }
            .display()
            .to_string();
        }
    }
    run(&GenerateArgs {
        out: out.clone(),
        seed: DEFAULT_SEED,
        scenes,
        smoke: false,
    })
    .unwrap();
    if update {
        run(&GenerateArgs {
            out: repo().join("fixtures/corpus-smoke"),
            seed: DEFAULT_SEED,
            scenes: vec![],
            smoke: true,
        })
        .unwrap();
        return;
    }
    let (got, want) = (files(&out), files(&corpus_dir()));
    assert_eq!(
        got.keys().collect::<Vec<_>>(),
        want.keys().collect::<Vec<_>>()
    );
    for (k, v) in &got {
        assert!(v == &want[k], "{k} differs from the committed file");
    }
    let smoke = scratch("smoke");
    run(&GenerateArgs {
        out: smoke.clone(),
        seed: DEFAULT_SEED,
        scenes: vec![],
        smoke: true,
    })
    .unwrap();
    assert_eq!(files(&smoke), files(&repo().join("fixtures/corpus-smoke")));
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&smoke);
}

fn object_box(scene: &Scene, id: u32) -> embodied_nav_mcp::geometry::OrientedBox {
    scene.object(id).unwrap().bbox()
}

/// Points along the path no more than 2 cm apart.
fn dense(path: &[[f64; 2]]) -> Vec<Vec2> {
    let mut out = vec![];
    for w in path.windows(2) {
        let (a, b) = (Vec2::new(w[0][0], w[0][1]), Vec2::new(w[1][0], w[1][1]));
        let n = ((a.distance(b) / 0.02).ceil() as usize).max(1);
        for k in 0..n {
            out.push(a + (b - a) * (k as f64 / n as f64));
        }
    }
    let l = path.last().unwrap();
    out.push(Vec2::new(l[0], l[1]));
    out
}

/// The reference path against its constraints, by the metric definitions.
fn check_path(scene: &Scene, constraints: &[Constraint], path: &[[f64; 2]]) -> Result<(), String> {
    let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
    if Vec2::new(path[0][0], path[0][1]).distance(spawn) > 1e-3 {
        return Err("does not start at the spawn".into());
    }
    let pts = dense(path);
    for c in constraints {
        let zone = match *c {
            Constraint::AvoidBetween { a, b } => KeepOut::corridor(
                &passage_segment(&object_box(scene, a), &object_box(scene, b)),
                CORRIDOR_HALF_WIDTH_M,
            ),
            Constraint::AvoidNear { object } => {
                KeepOut::near(&object_box(scene, object), NEAR_MARGIN_M)
            }
            _ => continue,
        };
        if pts.iter().any(|p| zone.contains(*p)) {
            return Err(format!("enters the keep-out of {c:?}"));
        }
    }
    // Each goal met at or after the point where the one before it was met.
    let mut from = 0usize;
    let goals: Vec<&Constraint> = constraints.iter().filter(|c| !c.is_keep_out()).collect();
    for c in &goals {
        let hit = match **c {
            Constraint::PassBetween { a, b } => {
                let p = passage_segment(&object_box(scene, a), &object_box(scene, b));
                (from.max(1)..pts.len())
                    .find(|&k| p.segment.intersects(&Segment2::new(pts[k - 1], pts[k])))
            }
            Constraint::GoTo { object }
            | Constraint::GoNear { object }
            | Constraint::StopAt { object }
            | Constraint::PassNear { object } => {
                let b = object_box(scene, object);
                (from..pts.len())
                    .find(|&k| footprint_distance(pts[k].x, pts[k].y, &b) <= TOLERANCE_M)
            }
            _ => None,
        };
        from = hit.ok_or_else(|| format!("{c:?} not met after the constraints before it"))?;
    }
    if let Some(Constraint::StopAt { object }) = goals.last() {
        let end = pts.last().unwrap();
        if footprint_distance(end.x, end.y, &object_box(scene, *object)) > TOLERANCE_M {
            return Err("does not end at the stop object".into());
        }
    }
    Ok(())
}

fn check_scene(l: &LoadedScene) -> Vec<String> {
    let scene = l.load_scene().unwrap();
    let mut bad = vec![];
    let seed = l.corpus.seed.unwrap();
    let params = GenerateParams::default();
    let g = generate_scene(&scene, &l.corpus.scene, seed, &params);
    let smoke = l.corpus.questions.len() == 3;
    if !smoke {
        assert_eq!(
            g.corpus.questions,
            l.corpus.questions,
            "{}: the committed questions are the generator's",
            l.file.display()
        );
    }
    for q in &l.corpus.questions {
        let label = |id: u32| scene.object(id).unwrap().label.clone();
        match &q.truth {
            Truth::InstructionFollowing {
                constraints,
                reference_path,
            } => {
                if let Err(e) = check_path(&scene, constraints, reference_path) {
                    bad.push(format!("{}: {e}", q.id));
                }
                for id in constraints.iter().flat_map(Constraint::objects) {
                    if !q.text.contains(&label(id)) {
                        bad.push(format!("{}: {:?} not named in the text", q.id, label(id)));
                    }
                }
                // "Avoid the X and stop at the Y": Y's footprint lies outside X's keep-out (a
                // destination near the object to avoid contradicts the instruction).
                for c in constraints {
                    let Constraint::AvoidNear { object } = *c else {
                        continue;
                    };
                    for dest in constraints.iter().filter(|d| !d.is_keep_out()) {
                        for id in dest.objects() {
                            let gap = footprint_gap_m(
                                &object_box(&scene, object),
                                &object_box(&scene, id),
                            );
                            if gap <= NEAR_MARGIN_M {
                                bad.push(format!(
                                    "{}: {:?} is {gap:.2} m from the keep-out's {:?}",
                                    q.id,
                                    label(id),
                                    label(object)
                                ));
                            }
                        }
                    }
                }
            }
            Truth::ObjectReference { target } => {
                if !q.text.contains(&label(*target)) {
                    bad.push(format!("{}: target label missing", q.id));
                }
            }
            Truth::Numerical { count, counted } => {
                if *count as usize != counted.len() {
                    bad.push(format!("{}: count {count} but {} ids", q.id, counted.len()));
                }
                let labels: BTreeSet<String> = counted.iter().map(|&i| label(i)).collect();
                if labels.len() != 1 {
                    bad.push(format!("{}: counted labels {labels:?}", q.id));
                }
            }
        }
    }
    // The claims behind the (full corpus's) questions: each expression names exactly its object;
    // the counting expression names exactly the counted ids.
    if !smoke {
        for spec in &g.specs {
            for (e, id) in &spec.names {
                let got = resolve(&scene, e, &params.relations);
                if got != Some(vec![*id]) {
                    bad.push(format!(
                        "{}: {:?} names {got:?}, not {id}",
                        spec.question.id,
                        e.text()
                    ));
                }
            }
            if let (Some(e), Truth::Numerical { counted, .. }) =
                (&spec.counted, &spec.question.truth)
                && resolve(&scene, e, &params.relations).as_ref() != Some(counted)
            {
                bad.push(format!("{}: counted ids differ", spec.question.id));
            }
            if let Truth::ObjectReference { target } = spec.question.truth
                && !spec.names.iter().any(|(_, id)| *id == target)
            {
                bad.push(format!(
                    "{}: the target has no expression",
                    spec.question.id
                ));
            }
        }
    }
    bad
}

#[test]
fn every_truth_holds_against_its_scene() {
    let mut bad = vec![];
    for dir in ["fixtures/corpus", "fixtures/corpus-smoke"] {
        for l in load_corpus(&repo().join(dir)).unwrap() {
            bad.extend(check_scene(&l));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// The checker above can fail: a path that cuts through a keep-out, or skips a destination.
#[test]
fn the_path_check_catches_bad_paths() {
    let loaded = load_corpus(&corpus_dir()).unwrap();
    let mut caught = 0;
    for l in &loaded {
        let scene = l.load_scene().unwrap();
        for q in &l.corpus.questions {
            if let Truth::InstructionFollowing {
                constraints,
                reference_path,
            } = &q.truth
            {
                // Spawn to the end in a straight line: misses what the path went round for.
                let direct = vec![reference_path[0], *reference_path.last().unwrap()];
                let shifted: Vec<[f64; 2]> =
                    reference_path.iter().map(|p| [p[0] + 5.0, p[1]]).collect();
                assert!(
                    check_path(&scene, constraints, &shifted).is_err(),
                    "{}",
                    q.id
                );
                if check_path(&scene, constraints, &direct).is_err() {
                    caught += 1;
                }
            }
        }
    }
    assert!(caught > 0);
}

#[test]
fn corpus_schema_is_current() {
    let schema = schemars::schema_for!(CorpusScene);
    let text = serde_json::to_string_pretty(&schema).unwrap() + "\n";
    let path = repo().join("schemas/corpus.schema.json");
    if std::env::var_os("UPDATE_SCHEMAS").is_some() {
        std::fs::write(&path, &text).unwrap();
        return;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == text,
        "schemas/corpus.schema.json is stale: run UPDATE_SCHEMAS=1 cargo test --test it corpus::"
    );
}
