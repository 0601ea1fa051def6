//! The MiniLM label matcher against the cosines measured in `../shared/models/README.md`, and the
//! selection of a matcher (`choose_matcher`). Skips, saying so, when the model files are not
//! named (`eval "$(scripts/fetch_models.sh)"` names them).

use std::path::PathBuf;
use std::time::Instant;

use embodied_nav_mcp::config::{Config, MINILM_MODEL_ENV, MINILM_TOKENIZER_ENV};
use embodied_nav_mcp::contract::LabelMatcher;
use embodied_nav_mcp::perception::matcher::minilm::{MiniLmMatcher, MiniLmParams};
use embodied_nav_mcp::perception::matcher::{MatcherSettings, choose_matcher};

fn model_files() -> Option<(PathBuf, PathBuf)> {
    let found = Config::from_env().matcher;
    match (found.model_path, found.tokenizer_path) {
        (Some(m), Some(t)) => Some((m, t)),
        _ => {
            eprintln!(
                "SKIP: {MINILM_MODEL_ENV} and {MINILM_TOKENIZER_ENV} unset and no model cache; \
                 run eval \"$(scripts/fetch_models.sh)\" to test the MiniLM matcher"
            );
            None
        }
    }
}

fn load() -> Option<MiniLmMatcher> {
    let (m, t) = model_files()?;
    match MiniLmMatcher::load(
        &m,
        &t,
        Config::from_env().detector.ort_library.as_deref(),
        MiniLmParams::default(),
    ) {
        Ok(x) => Some(x),
        Err(e) => panic!("the model files are named but MiniLM does not load: {e}"),
    }
}

#[test]
fn minilm_reproduces_the_measured_cosines() {
    let Some(m) = load() else { return };
    // ../shared/models/README.md, measured with the same files.
    for (a, b, expected) in [
        ("sofa", "couch", 0.855),
        ("fridge", "refrigerator", 0.965),
        ("television", "tv", 0.958),
        ("the plant in a pot", "potted plant", 0.852),
    ] {
        let c = m.cosine(a, b).expect("cosine");
        eprintln!("{a} / {b}: {c:.3} (README {expected})");
        assert!(
            (c - expected).abs() <= 0.02,
            "{a}/{b}: {c:.3}, README {expected}"
        );
        assert!(m.same(a, b), "{a}/{b} should be one class");
        assert!((m.similarity(b, a) - m.similarity(a, b)).abs() < 1e-9);
    }
    for (a, b) in [
        ("sofa", "refrigerator"),
        ("tv", "potted plant"),
        ("chair", "toilet"),
        ("bed", "microwave"),
    ] {
        let s = m.similarity(a, b);
        eprintln!("{a} / {b}: {s:.3}");
        assert!(s < 0.6, "{a}/{b}: {s:.3} should be unrelated");
        assert!(!m.same(a, b));
    }
    assert_eq!(m.similarity("Chair", "chair"), 1.0);
}

#[test]
fn minilm_best_match_picks_the_class_and_is_cached() {
    let Some(m) = load() else { return };
    let prior: Vec<String> = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/vocab_prior100.txt"),
    )
    .expect("prior vocabulary")
    .lines()
    .map(str::trim)
    .filter(|l| !l.is_empty())
    .map(str::to_string)
    .collect();
    let pick = |phrase: &str| m.best_match(phrase, &prior).map(|(i, _)| prior[i].as_str());
    assert_eq!(pick("couch"), Some("sofa"));
    assert_eq!(pick("fridge"), Some("refrigerator"));
    assert_eq!(pick("television"), Some("tv"));
    assert_eq!(pick("the plant in a pot"), Some("potted plant"));
    // Warm: every class embedded once. Then a frame's worth of calls is dot products only.
    let t0 = Instant::now();
    for _ in 0..30 {
        let _ = m.best_match("couch", &prior);
    }
    let per_call_ms = t0.elapsed().as_secs_f64() * 1e3 / 30.0;
    eprintln!(
        "best_match over {} classes, cached: {per_call_ms:.3} ms",
        prior.len()
    );
    // An inference is milliseconds; 100 of them would be far above this.
    assert!(
        per_call_ms < 20.0,
        "best_match not cached: {per_call_ms} ms"
    );
}

#[test]
fn choose_matcher_picks_minilm_with_files_and_lexical_without() {
    let missing = MatcherSettings {
        model_path: Some(PathBuf::from("/nonexistent/minilm.onnx")),
        tokenizer_path: Some(PathBuf::from("/nonexistent/tokenizer.json")),
        ..MatcherSettings::default()
    };
    let fallback = choose_matcher(&missing);
    assert_eq!(fallback.name(), "lexical");
    assert!(fallback.same("couches", "sofa"));
    assert_eq!(fallback.threshold(), 0.85);
    if model_files().is_none() {
        return;
    }
    let m = choose_matcher(&Config::from_env().matcher_settings());
    assert_eq!(m.name(), "minilm");
    assert_eq!(m.threshold(), 0.7);
    assert!(m.same("sofa", "couch"));
}

fn prior() -> Vec<String> {
    std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/vocab_prior100.txt"),
    )
    .expect("prior vocabulary")
    .lines()
    .map(str::trim)
    .filter(|l| !l.is_empty())
    .map(str::to_string)
    .collect()
}

fn fixture_labels() -> Vec<String> {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let mut labels = std::collections::BTreeSet::new();
    for entry in std::fs::read_dir(dir).expect("scenes") {
        let path = entry.expect("entry").path();
        if path.extension().is_some_and(|e| e == "json") {
            let v: serde_json::Value =
                serde_json::from_str(&std::fs::read_to_string(&path).expect("read")).expect("json");
            for o in v["objects"].as_array().into_iter().flatten() {
                if let Some(l) = o["label"].as_str() {
                    labels.insert(l.to_string());
                }
            }
        }
    }
    labels.into_iter().collect()
}

#[test]
fn fixture_labels_meet_the_prior_vocabulary_through_both_matchers() {
    let prior = prior();
    let lexical = choose_matcher(&MatcherSettings {
        model_path: Some(PathBuf::from("/nonexistent")),
        ..MatcherSettings::default()
    });
    let minilm = load();
    let mut agree = 0;
    let labels = fixture_labels();
    for l in &labels {
        let pick =
            |m: &dyn LabelMatcher| m.best_match(l, &prior).map(|(i, s)| (prior[i].clone(), s));
        let lex = pick(lexical.as_ref());
        let mini = minilm.as_ref().and_then(|m| pick(m));
        eprintln!("{l:>20}: lexical {lex:?}  minilm {mini:?}");
        if minilm.is_some() && mini.as_ref().map(|p| &p.0) == lex.as_ref().map(|p| &p.0) {
            agree += 1;
        }
    }
    // Compound labels find their head class through both.
    for (label, class) in [
        ("office chair", "chair"),
        ("table lamp", "lamp"),
        ("kitchen counter", "counter"),
        ("tv remote", "remote"),
    ] {
        let got = lexical
            .best_match(label, &prior)
            .map(|(i, _)| prior[i].as_str());
        assert_eq!(got, Some(class), "lexical: {label}");
        if let Some(m) = &minilm {
            let got = m.best_match(label, &prior).map(|(i, _)| prior[i].as_str());
            assert_eq!(got, Some(class), "minilm: {label}");
        }
    }
    if minilm.is_some() {
        eprintln!(
            "{agree} of {} fixture labels: same prior class from both",
            labels.len()
        );
    }
}

#[test]
fn the_matcher_section_of_the_configuration_reaches_the_settings() {
    let c: embodied_nav_mcp::config::Config =
        toml::from_str("[matcher]\nminilm_threshold = 0.75\nlexical_threshold = 0.8\n")
            .expect("parses");
    let s = c.matcher.settings();
    assert_eq!(s.minilm.threshold, 0.75);
    assert_eq!(s.lexical.threshold, 0.8);
    assert_eq!(s.minilm.max_tokens, 32);
    assert!(
        toml::from_str::<embodied_nav_mcp::config::Config>("[matcher]\nthreshold = 0.7\n").is_err()
    );
}

/// The palette detector with the server's matchers and the prior vocabulary: objects whose label
/// the matcher maps into the prior are reported as that class, others not at all.
#[test]
fn palette_detector_with_the_real_matchers_reports_prior_classes() {
    use embodied_nav_mcp::contract::{Detector, Image};
    use embodied_nav_mcp::geometry::Pose;
    use embodied_nav_mcp::geometry::camera::{Equirect, Gnomonic, resample_face};
    use embodied_nav_mcp::sim::detector::{PaletteDetector, PaletteDetectorParams};
    use embodied_nav_mcp::sim::palette::Palette;
    use embodied_nav_mcp::sim::render::render_panorama;
    use embodied_nav_mcp::sim::scene_io::load_scene;

    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = load_scene(&dir.join("fixtures/scenes/living_room.json")).expect("scene");
    let s = &scene.spawn;
    let pano = render_panorama(
        &scene,
        &Palette::new(&scene),
        &Pose::new(s.x, s.y, 0.0, s.yaw_rad),
    );
    let faces: Vec<Image> = Gnomonic::ring(4, 110f64.to_radians(), 640)
        .iter()
        .map(|g| Image {
            width: 640,
            height: 640,
            rgb: resample_face(&Equirect::CHALLENGE, &pano.rgb, g),
        })
        .collect();
    let prior = prior();
    let mut matchers = vec![choose_matcher(&MatcherSettings {
        model_path: Some(PathBuf::from("/nonexistent")),
        ..MatcherSettings::default()
    })];
    if model_files().is_some() {
        matchers.push(choose_matcher(&Config::from_env().matcher_settings()));
    }
    for matcher in matchers {
        let mut d =
            PaletteDetector::new(&scene, matcher.clone(), PaletteDetectorParams::exact(), 1);
        d.set_vocabulary(&prior).expect("open vocabulary");
        let (mut visible, mut in_vocab, mut reported) = (0, 0, 0);
        for face in &faces {
            let dets = d.detect(face, 0, 0.4).expect("detect");
            let truth = d.last_truth().clone();
            for (det, id) in dets.iter().zip(&truth.detection_ids) {
                let v = truth
                    .visible
                    .iter()
                    .find(|v| v.object_id == *id)
                    .expect("visible");
                assert_eq!(v.class.as_deref(), Some(det.label.as_str()));
                assert!(
                    matcher.same(&v.label, &det.label),
                    "{} as {}",
                    v.label,
                    det.label
                );
                assert!(prior.contains(&det.label));
            }
            visible += truth.visible.len();
            in_vocab += truth.visible.iter().filter(|v| v.class.is_some()).count();
            reported += dets.len();
        }
        eprintln!(
            "{}: {visible} sightings, {in_vocab} of them in the prior vocabulary, {reported} reported",
            matcher.name()
        );
        assert_eq!(
            reported, in_vocab,
            "exact: every in-vocabulary sighting reported"
        );
        assert!(
            in_vocab * 2 >= visible,
            "{in_vocab} of {visible} in the prior"
        );
    }
}
