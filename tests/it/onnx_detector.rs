//! The ONNX detector end to end through ONNX Runtime: NanoDet-m on the two photographs of
//! `../shared/models/` against the onnxruntime Python reference (`scripts/onnx/nanodet_reference.py`,
//! boxes within 2 px), the tiny YOLO-World-layout models of `scripts/onnx/make_tiny_models.py`
//! against theirs, the tiny SAM-layout pair of `scripts/onnx/make_tiny_sam.py` (the optional
//! segmentation stage) against its masks, and the refusals: a missing or non-ONNX-Runtime library, a missing model, a model
//! of unknown layout, a closed vocabulary asked for a class it lacks.
//!
//! Needs `EMBODIED_NAV_ORT_LIB` (scripts/test.sh sets it) and, for NanoDet,
//! `EMBODIED_NAV_SHARED_MODELS`; a test skips with a message only when its variable is unset. ONNX
//! Runtime allows one library per process, so every test here (and every other suite of the `it`
//! binary) loads the same one, and the case of a library that is not ONNX Runtime runs in a child
//! process of this binary.
//!
//! The benchmark (NanoDet on four 416x416 faces) is `#[ignore]`d:
//! `cargo test --release --test it onnx_detector::bench_nanodet -- --ignored --nocapture`.

use std::path::{Path, PathBuf};

use embodied_nav_mcp::config::ORT_LIB_ENV;
use embodied_nav_mcp::contract::detect::Segmenter;
use embodied_nav_mcp::contract::detect::{Detection, Detector, DetectorError};
use embodied_nav_mcp::contract::sensors::Image;
use embodied_nav_mcp::perception::onnx::classes::same_class;
use embodied_nav_mcp::perception::onnx::layout::LayoutKind;
use embodied_nav_mcp::perception::onnx::runtime;
use embodied_nav_mcp::perception::onnx::{
    OnnxDetector, OnnxDetectorParams, SamParams, SamResize, SamSegmenter, TableEmbedder,
    bench_nanodet,
};
use serde_json::Value;

const SHARED_ENV: &str = "EMBODIED_NAV_SHARED_MODELS";
/// Set in the child process of `a_library_that_is_not_onnx_runtime_is_refused`.
const CHILD_PROBE_ENV: &str = "EMBODIED_NAV_ORT_CHILD_PROBE";
/// The reference boxes' tolerance (issue #5: within 2 px).
const BOX_TOLERANCE_PX: f64 = 2.0;

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

fn ort_lib(test: &str) -> Option<PathBuf> {
    let lib = std::env::var_os(ORT_LIB_ENV).map(PathBuf::from);
    if lib.is_none() {
        eprintln!("{test}: SKIPPED: {ORT_LIB_ENV} is unset (scripts/fetch_models.sh prints it)");
    }
    lib
}

fn shared_models(test: &str) -> Option<PathBuf> {
    let dir = std::env::var_os(SHARED_ENV).map(PathBuf::from);
    if dir.is_none() {
        eprintln!("{test}: SKIPPED: {SHARED_ENV} is unset (the folder of nanodet-m-coco80.onnx)");
    }
    dir
}

fn load_image(path: &Path) -> Image {
    let rgb = image::open(path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .to_rgb8();
    Image {
        width: rgb.width(),
        height: rgb.height(),
        rgb: rgb.into_raw(),
    }
}

fn reference(name: &str) -> Value {
    let path = repo(&format!("fixtures/reference/{name}"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn params(model: PathBuf, lib: PathBuf) -> OnnxDetectorParams {
    OnnxDetectorParams {
        ort_library: Some(lib),
        ..OnnxDetectorParams::new(model)
    }
}

/// Every reference detection has a detection of its label within the tolerance on each side, and
/// nothing else was reported.
fn assert_matches_reference(got: &[Detection], want: &Value, what: &str) {
    let want = want
        .as_array()
        .unwrap_or_else(|| panic!("{what}: no detections list"));
    assert_eq!(
        got.len(),
        want.len(),
        "{what}: got {got:#?}, reference {want:#?}"
    );
    for w in want {
        let label = w["label"].as_str().unwrap_or_default();
        let bbox: Vec<f64> = w["bbox_px"]
            .as_array()
            .map(|a| a.iter().filter_map(Value::as_f64).collect())
            .unwrap_or_default();
        let score = w["score"].as_f64().unwrap_or(f64::NAN);
        let hit = got.iter().find(|d| {
            same_class(&d.label, label)
                && d.bbox_px
                    .iter()
                    .zip(&bbox)
                    .all(|(g, r)| (g - r).abs() <= BOX_TOLERANCE_PX)
        });
        let Some(hit) = hit else {
            panic!("{what}: no {label} within {BOX_TOLERANCE_PX} px of {bbox:?}; got {got:#?}");
        };
        assert!(
            (hit.score - score).abs() < 0.02,
            "{what}: {label} scored {} against {score}",
            hit.score
        );
        assert!(hit.mask.is_none(), "masks are the loop's (eroded boxes)");
        let off_px = hit
            .bbox_px
            .iter()
            .zip(&bbox)
            .map(|(g, r)| (g - r).abs())
            .fold(0.0, f64::max);
        eprintln!(
            "{what}: {label} {:.3} (reference {score:.3}), box off by at most {off_px:.2} px",
            hit.score
        );
    }
}

#[test]
fn nanodet_on_the_photographs_matches_the_onnxruntime_reference() {
    let test = "nanodet_on_the_photographs_matches_the_onnxruntime_reference";
    let (Some(lib), Some(shared)) = (ort_lib(test), shared_models(test)) else {
        return;
    };
    let reference = reference("nanodet_reference.json");
    let floor = reference["score_floor"].as_f64().unwrap_or(0.36);
    let mut det = OnnxDetector::open(&params(shared.join("nanodet-m-coco80.onnx"), lib), None)
        .expect("NanoDet opens");
    assert_eq!(det.layout().kind(), LayoutKind::NanoDet);
    assert!(det.vocabulary_fixed());
    assert_eq!(det.vocabulary().len(), 80);
    // ../shared/models/README.md's labels for each photograph.
    let readme = [
        ("dog.jpg", ["bicycle", "dog", "truck"]),
        ("person.jpg", ["person", "horse", "dog"]),
    ];
    for (photo, labels) in readme {
        let img = load_image(&shared.join(photo));
        let got = det.detect(&img, 0, floor).expect("detect");
        let mut got_labels: Vec<&str> = got.iter().map(|d| d.label.as_str()).collect();
        got_labels.sort();
        let mut want = labels.to_vec();
        want.sort();
        assert_eq!(got_labels, want, "{photo}: {got:#?}");
        assert_matches_reference(&got, &reference["images"][photo]["detections"], photo);
        for d in &got {
            let [x0, y0, x1, y1] = d.bbox_px;
            assert!(0.0 <= x0 && x0 < x1 && x1 <= img.width as f64, "{d:?}");
            assert!(0.0 <= y0 && y0 < y1 && y1 <= img.height as f64, "{d:?}");
        }
    }

    // A 640x640 face, as the perception loop hands them (the photo stretched): the same objects,
    // boxes in the face's pixels.
    let dog = image::open(shared.join("dog.jpg"))
        .expect("dog.jpg")
        .resize_exact(640, 640, image::imageops::FilterType::Triangle)
        .to_rgb8();
    let face = Image {
        width: 640,
        height: 640,
        rgb: dog.into_raw(),
    };
    let got = det.detect(&face, 0, floor).expect("detect");
    let bicycle = got
        .iter()
        .find(|d| d.label == "bicycle")
        .expect("a bicycle");
    let want = &reference["images"]["dog.jpg"]["detections"][0]["bbox_px"];
    let (sx, sy) = (640.0 / 768.0, 640.0 / 576.0);
    for (i, s) in [sx, sy, sx, sy].into_iter().enumerate() {
        let r = want[i].as_f64().unwrap_or(f64::NAN) * s;
        assert!(
            (bicycle.bbox_px[i] - r).abs() < 6.0,
            "{bicycle:?} against {want}"
        );
    }
    assert!(got.iter().any(|d| d.label == "dog"), "{got:#?}");

    // A closed vocabulary: a subset filters the reports; a class the model lacks is refused and
    // the vocabulary stays as it was.
    det.set_vocabulary(&["Dog".to_string(), "horse".to_string()])
        .expect("a subset is accepted");
    let img = load_image(&shared.join("person.jpg"));
    let got = det.detect(&img, 0, floor).expect("detect");
    let labels: Vec<&str> = got.iter().map(|d| d.label.as_str()).collect();
    assert_eq!(labels, vec!["horse", "dog"]);
    let refused = det.set_vocabulary(&["dog".to_string(), "sofa".to_string()]);
    assert_eq!(
        refused,
        Err(DetectorError::VocabFixed(vec!["sofa".to_string()]))
    );
    assert_eq!(
        det.vocabulary(),
        vec!["dog".to_string(), "horse".to_string()]
    );
    // The paper's floor (0.4) drops nothing here but is applied.
    let paper = det.detect(&img, 0, 0.4).expect("detect");
    assert!(paper.iter().all(|d| d.score >= 0.4));
}

#[test]
fn tiny_yolo_with_baked_classes_decodes_the_coloured_squares() {
    let Some(lib) = ort_lib("tiny_yolo_with_baked_classes_decodes_the_coloured_squares") else {
        return;
    };
    let reference = reference("tiny_yolo_reference.json");
    let mut det = OnnxDetector::open(
        &params(repo("fixtures/models/tiny_yolo_baked.onnx"), lib.clone()),
        None,
    )
    .expect("opens");
    assert_eq!(det.layout().kind(), LayoutKind::YoloBaked);
    // Names from the `names` metadata, as ultralytics writes it.
    assert_eq!(det.vocabulary(), vec!["cup", "potted plant", "book"]);
    assert!(det.vocabulary_fixed());
    let img = load_image(&repo("fixtures/models/tiny_test.png"));
    let got = det.detect(&img, 0, 0.4).expect("detect");
    assert_matches_reference(&got, &reference["baked"], "baked");
    // The red square at x [32, 80), y [8, 56) is the cup, exactly (the window of its cell).
    let cup = got.iter().find(|d| d.label == "cup").expect("a cup");
    assert_eq!(cup.bbox_px, [32.0, 8.0, 80.0, 56.0]);

    // A sidecar next to the model names the classes instead of the metadata.
    let dir = std::env::temp_dir().join(format!("onnx_detector_sidecar_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let copy = dir.join("colours.onnx");
    std::fs::copy(repo("fixtures/models/tiny_yolo_baked.onnx"), &copy).expect("copy");
    std::fs::write(dir.join("colours.names.txt"), "red\ngreen\nblue\n").expect("sidecar");
    let mut det = OnnxDetector::open(&params(copy.clone(), lib.clone()), None).expect("opens");
    let labels: Vec<String> = det
        .detect(&img, 0, 0.4)
        .expect("detect")
        .into_iter()
        .map(|d| d.label)
        .collect();
    assert_eq!(labels, vec!["blue", "red"]);
    // A sidecar that disagrees with the output's class count is a layout error.
    std::fs::write(dir.join("colours.names.txt"), "red\ngreen\n").expect("sidecar");
    let err = OnnxDetector::open(&params(copy, lib), None).err();
    assert!(
        matches!(err, Some(DetectorError::Layout(ref m)) if m.contains("3 classes but 2 names")),
        "{err:?}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn tiny_yolo_with_text_embeddings_takes_any_vocabulary_in_chunks() {
    let Some(lib) = ort_lib("tiny_yolo_with_text_embeddings_takes_any_vocabulary_in_chunks") else {
        return;
    };
    let reference = reference("tiny_yolo_reference.json");
    let model = repo("fixtures/models/tiny_yolo_text.onnx");
    // Without an embedder the open layout cannot be used.
    let err = OnnxDetector::open(&params(model.clone(), lib.clone()), None).err();
    assert!(
        matches!(err, Some(DetectorError::Layout(ref m)) if m.contains("txt_feats [1, 2, 3]")),
        "{err:?}"
    );
    let embedder =
        TableEmbedder::from_json_file(&repo("fixtures/models/tiny_yolo_text.embeddings.json"))
            .expect("embeddings");
    let mut det = OnnxDetector::open(&params(model, lib), Some(Box::new(embedder))).expect("opens");
    assert_eq!(det.layout().kind(), LayoutKind::YoloText);
    assert!(!det.vocabulary_fixed());
    let img = load_image(&repo("fixtures/models/tiny_test.png"));
    assert_eq!(det.detect(&img, 0, 0.4), Ok(vec![]), "empty vocabulary");
    // Three classes on a model that takes two a run: two runs, the second padded.
    let vocab: Vec<String> = reference["text_vocabulary"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|v| v.as_str().map(String::from))
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(vocab.len(), 3);
    det.set_vocabulary(&vocab)
        .expect("any phrase with an embedding");
    assert_eq!(det.vocabulary(), vocab);
    let got = det.detect(&img, 0, 0.4).expect("detect");
    assert_matches_reference(&got, &reference["text"], "text");
    let white = got
        .iter()
        .find(|d| d.label == "white box")
        .expect("white box");
    assert_eq!(white.bbox_px, [0.0, 56.0, 48.0, 104.0]);
    // A new vocabulary re-targets the same model: only the green plant, which is not in the image.
    det.set_vocabulary(&["green plant".to_string()])
        .expect("set");
    assert_eq!(det.detect(&img, 0, 0.4), Ok(vec![]));
    // A phrase the embedder cannot embed is an error, and the vocabulary is kept.
    assert!(det.set_vocabulary(&["purple cow".to_string()]).is_err());
    assert_eq!(det.vocabulary(), vec!["green plant".to_string()]);
}

/// The segmentation stage on the tiny SAM-layout pair of `scripts/onnx/make_tiny_sam.py`: the
/// masks of three prompt boxes (a red disc, a blue bar, bare grey) against the onnxruntime
/// reference, and a decoder of no SAM layout refused.
#[test]
fn tiny_sam_masks_the_object_inside_each_box_as_the_reference_does() {
    let Some(lib) = ort_lib("tiny_sam_masks_the_object_inside_each_box_as_the_reference_does")
    else {
        return;
    };
    let reference = reference("tiny_sam_reference.json");
    let params = SamParams {
        ort_library: Some(lib.clone()),
        ..SamParams::new(
            repo("fixtures/models/tiny_sam_encoder.onnx"),
            repo("fixtures/models/tiny_sam_decoder.onnx"),
        )
    };
    let mut seg = SamSegmenter::open(&params).expect("opens");
    // The decoder takes orig_im_size: SAM 1's longest-side geometry, on the encoder's 64 px.
    assert_eq!(seg.layout().resize, SamResize::LongestSide);
    assert_eq!(seg.layout().input_side_px, 64);
    let img = load_image(&repo("fixtures/models/tiny_sam_test.png"));
    let want = reference["masks"].as_array().expect("masks");
    let boxes: Vec<[f64; 4]> = want
        .iter()
        .map(|m| {
            let b: Vec<f64> = m["box"]
                .as_array()
                .expect("box")
                .iter()
                .map(|v| v.as_f64().expect("number"))
                .collect();
            [b[0], b[1], b[2], b[3]]
        })
        .collect();
    let got = seg.segment(&img, &boxes).expect("segments");
    assert_eq!(got.len(), 3);
    for (i, (m, w)) in got.iter().zip(want).enumerate() {
        let area = w["area"].as_u64().expect("area") as usize;
        let Some(m) = m else {
            assert_eq!(
                area, 0,
                "box {i}: no mask, but the reference has {area} pixels"
            );
            continue;
        };
        let rows: Vec<&str> = w["rows"]
            .as_array()
            .expect("rows")
            .iter()
            .map(|r| r.as_str().expect("row"))
            .collect();
        assert_eq!(
            (m.x0 as u64, m.y0 as u64, m.width as u64, m.height as u64),
            (
                w["x0"].as_u64().expect("x0"),
                w["y0"].as_u64().expect("y0"),
                w["width"].as_u64().expect("width"),
                w["height"].as_u64().expect("height")
            ),
            "box {i}: the mask covers the box"
        );
        let mut differ = 0;
        for (r, row) in rows.iter().enumerate() {
            for (c, bit) in row.chars().enumerate() {
                let set = m.contains(m.x0 as i64 + c as i64, m.y0 as i64 + r as i64);
                if set != (bit == '1') {
                    differ += 1;
                }
            }
        }
        // Edge pixels may flip on float rounding; the shape must be the reference's.
        assert!(
            differ * 100 <= area,
            "box {i}: {differ} of {area} pixels differ from the reference"
        );
        // It is the object, not the box: the disc leaves the box's corners out.
        let cells = (m.width * m.height) as usize;
        assert!(
            m.area() < cells * 9 / 10,
            "box {i}: {} of {cells} set",
            m.area()
        );
        assert!(!m.contains(m.x0 as i64, m.y0 as i64), "box {i}: corner set");
    }
    assert!(got[2].is_none(), "bare grey holds no object");

    // A decoder of no SAM layout, and a missing encoder, are errors.
    let bad = SamParams {
        decoder_path: repo("fixtures/models/tiny_unknown.onnx"),
        ..params.clone()
    };
    let err = SamSegmenter::open(&bad).err();
    assert!(
        matches!(err, Some(DetectorError::Layout(ref m)) if m.contains("SAM prompt input")),
        "{err:?}"
    );
    let missing = SamParams {
        encoder_path: repo("fixtures/models/no_such_encoder.onnx"),
        ..params
    };
    let err = SamSegmenter::open(&missing).err();
    assert!(matches!(err, Some(DetectorError::Model(_))), "{err:?}");
}

#[test]
fn missing_and_unknown_models_and_bad_libraries_are_errors_not_panics() {
    let Some(lib) = ort_lib("missing_and_unknown_models_and_bad_libraries_are_errors_not_panics")
    else {
        return;
    };
    let code = |r: Result<OnnxDetector, DetectorError>| r.err().map(|e| e.code());
    // Library: missing, and not a library at all (checked before any loading).
    let mut p = params(repo("fixtures/models/tiny_yolo_baked.onnx"), lib.clone());
    p.ort_library = Some(PathBuf::from("/nonexistent/libonnxruntime.so"));
    assert_eq!(code(OnnxDetector::open(&p, None)), Some("detector_runtime"));
    p.ort_library = Some(repo("Cargo.toml"));
    let err = OnnxDetector::open(&p, None).err();
    assert!(
        matches!(err, Some(DetectorError::Runtime(ref m)) if m.contains("not a shared library")),
        "{err:?}"
    );
    // Model: missing, not ONNX, of no known layout, of another layout than configured.
    let missing = params(repo("fixtures/models/absent.onnx"), lib.clone());
    assert_eq!(
        code(OnnxDetector::open(&missing, None)),
        Some("detector_model")
    );
    let not_onnx = params(repo("fixtures/models/tiny_test.png"), lib.clone());
    assert_eq!(
        code(OnnxDetector::open(&not_onnx, None)),
        Some("detector_model")
    );
    let unknown = params(repo("fixtures/models/tiny_unknown.onnx"), lib.clone());
    let err = OnnxDetector::open(&unknown, None).err();
    assert!(
        matches!(err, Some(DetectorError::Layout(ref m)) if m.contains("logits [1, 3]")),
        "{err:?}"
    );
    let mut wrong = params(repo("fixtures/models/tiny_yolo_baked.onnx"), lib.clone());
    wrong.expect_layout = Some(LayoutKind::NanoDet);
    let err = OnnxDetector::open(&wrong, None).err();
    assert!(
        matches!(err, Some(DetectorError::Layout(ref m)) if m.contains("configured layout nanodet")),
        "{err:?}"
    );
    // An image whose bytes do not match its size.
    let mut det = OnnxDetector::open(
        &params(repo("fixtures/models/tiny_yolo_baked.onnx"), lib),
        None,
    )
    .expect("opens");
    let bad = Image {
        width: 4,
        height: 4,
        rgb: vec![0; 10],
    };
    assert_eq!(
        det.detect(&bad, 0, 0.4).err().map(|e| e.code()),
        Some("detector_image")
    );
}

/// A shared library that is not ONNX Runtime, loaded first in a fresh process (this binary, re-run
/// on `child_process_loads_a_non_onnx_runtime_library`), is refused; the real one then still loads.
#[test]
fn a_library_that_is_not_onnx_runtime_is_refused() {
    let Some(lib) = ort_lib("a_library_that_is_not_onnx_runtime_is_refused") else {
        return;
    };
    let candidates = [
        "/lib/x86_64-linux-gnu/libm.so.6",
        "/usr/lib/x86_64-linux-gnu/libm.so.6",
        "/lib/aarch64-linux-gnu/libm.so.6",
        "/usr/lib/aarch64-linux-gnu/libm.so.6",
        "/lib64/libm.so.6",
        "/usr/lib64/libm.so.6",
    ];
    let Some(libm) = candidates.iter().map(Path::new).find(|p| p.is_file()) else {
        eprintln!("a_library_that_is_not_onnx_runtime_is_refused: SKIPPED: no libm.so.6 found");
        return;
    };
    let exe = std::env::current_exe().expect("test binary path");
    let out = std::process::Command::new(exe)
        .args([
            "--exact",
            "onnx_detector::child_process_loads_a_non_onnx_runtime_library",
            "--include-ignored",
            "--nocapture",
        ])
        .env(CHILD_PROBE_ENV, libm)
        .env(ORT_LIB_ENV, &lib)
        .output()
        .expect("run the child");
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains("1 passed"),
        "child failed:\n{stdout}\n{stderr}"
    );
}

/// The child half of `a_library_that_is_not_onnx_runtime_is_refused` (does nothing when run on its
/// own, without the probe variable).
#[test]
#[ignore = "run by a_library_that_is_not_onnx_runtime_is_refused in a child process"]
fn child_process_loads_a_non_onnx_runtime_library() {
    let Some(probe) = std::env::var_os(CHILD_PROBE_ENV).map(PathBuf::from) else {
        eprintln!("child_process_loads_a_non_onnx_runtime_library: only meaningful as the child");
        return;
    };
    let err = runtime::ensure_runtime(Some(&probe)).err();
    assert!(
        matches!(err, Some(DetectorError::Runtime(ref m)) if m.contains("OrtGetApiBase")),
        "{err:?}"
    );
    let lib = std::env::var_os(ORT_LIB_ENV).map(PathBuf::from);
    assert!(
        runtime::ensure_runtime(lib.as_deref()).is_ok(),
        "a failed load must not poison the process"
    );
}

#[test]
#[ignore = "benchmark: cargo test --release --test it onnx_detector::bench_nanodet -- --ignored --nocapture"]
fn bench_nanodet_four_faces() {
    let (Some(lib), Some(shared)) = (ort_lib("bench_nanodet"), shared_models("bench_nanodet"))
    else {
        return;
    };
    let photo = load_image(&shared.join("dog.jpg"));
    for threads in [1, 2] {
        let p = OnnxDetectorParams {
            intra_op_threads: threads,
            ..params(shared.join("nanodet-m-coco80.onnx"), lib.clone())
        };
        let b = bench_nanodet(&p, &photo, 15).expect("bench");
        eprintln!(
            "bench_nanodet: four 416x416 faces, {} intra-op threads: median {:.1} ms, min {:.1} ms \
             over {} passes ({} detections)",
            b.intra_op_threads,
            b.four_faces_median_ms,
            b.four_faces_min_ms,
            b.repeats,
            b.detections_last_pass
        );
        assert!(b.four_faces_median_ms.is_finite());
    }
}
