//! [`OnnxDetector`]: a [`Detector`] over an ONNX model through `ort`, for NanoDet-m (COCO, a real
//! closed-vocabulary model) and the YOLO-World exports users have (vocabulary baked in, or text
//! embeddings as an input).
//!
//! Per face: preprocess (NanoDet: plain resize, BGR, mean/std; YOLO: letterbox, RGB / 255, pad 114),
//! one inference (an open-vocabulary model with a static class dimension K runs once per K
//! classes), decode into the face's pixels, best admitted class per anchor, the score floor, boxes
//! clamped to the image, per-class NMS (paper: IoU 0.5). Masks are `None`: the perception loop
//! erodes the box. The layout comes from the model's inputs and outputs ([`super::layout`]).
//!
//! Vocabulary: a closed model's classes come from the COCO table (NanoDet, 80 classes), the
//! `names` metadata ultralytics writes, or a sidecar `<model>.names.json|txt`;
//! [`Detector::set_vocabulary`] then selects a subset and refuses other classes with
//! [`DetectorError::VocabFixed`]. An open model turns each class into a text embedding through a
//! [`ClassEmbedder`] (the wiring backs it with a text encoder; [`TableEmbedder`] reads embeddings
//! exported offline), L2-normalised as YOLO-World's text head normalises them.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use ort::session::Session;

use super::classes::{COCO_CLASSES, display_name, parse_names, same_class, sidecar_names};
use super::decode::{self, Anchors, NanoLevel};
use super::layout::{Layout, LayoutKind, classify};
use super::preprocess::{check_rgb8, letterbox_tensor, nanodet_tensor};
use super::runtime::{self, OutputTensor, tensor_infos};
use crate::contract::detect::{Detection, Detector, DetectorError};
use crate::contract::sensors::Image;

/// Phrase -> text embedding, for an open-vocabulary model's text input.
pub trait ClassEmbedder: Send {
    /// A short name for traces ("minilm", "table:clip").
    fn name(&self) -> &str;

    /// The embedding of `phrase` (any scale: the detector L2-normalises it).
    fn embed(&self, phrase: &str) -> Result<Vec<f32>, String>;
}

/// Embeddings computed offline (e.g. with the exporter's CLIP text encoder) and stored as JSON
/// `{"phrase": [f32, ...], ...}`; phrases compare as class names do (case, `_`/space).
#[derive(Debug, Clone, PartialEq)]
pub struct TableEmbedder {
    name: String,
    table: HashMap<String, Vec<f32>>,
}

impl TableEmbedder {
    pub fn from_json_file(path: &Path) -> Result<TableEmbedder, DetectorError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| DetectorError::Model(format!("{}: {e}", path.display())))?;
        let raw: HashMap<String, Vec<f32>> = serde_json::from_str(&text)
            .map_err(|e| DetectorError::Model(format!("{}: {e}", path.display())))?;
        Ok(TableEmbedder {
            name: format!("table:{}", path.display()),
            table: raw.into_iter().map(|(k, v)| (key(&k), v)).collect(),
        })
    }

    /// The phrases the table holds.
    pub fn phrases(&self) -> Vec<String> {
        let mut p: Vec<String> = self.table.keys().cloned().collect();
        p.sort();
        p
    }
}

fn key(phrase: &str) -> String {
    display_name(phrase).to_lowercase()
}

impl ClassEmbedder for TableEmbedder {
    fn name(&self) -> &str {
        &self.name
    }

    fn embed(&self, phrase: &str) -> Result<Vec<f32>, String> {
        self.table.get(&key(phrase)).cloned().ok_or_else(|| {
            format!(
                "no embedding for {phrase:?} in {} (it holds {} phrases)",
                self.name,
                self.table.len()
            )
        })
    }
}

/// What the detector needs from the configuration (`[detector]`, `config::DetectorSection`).
#[derive(Debug, Clone, PartialEq)]
pub struct OnnxDetectorParams {
    pub model_path: PathBuf,
    /// The layout the model must have; `None` takes whatever the inspection finds.
    pub expect_layout: Option<LayoutKind>,
    /// Input side for models whose input H/W are dynamic (YOLO-World exports: 640).
    pub input_size_px: u32,
    /// Per-class NMS: suppress boxes overlapping a better one of their class above this IoU
    /// (paper: 0.5).
    pub nms_iou: f64,
    /// `libonnxruntime.so`; `None`: the one this process already loaded (else an error).
    pub ort_library: Option<PathBuf>,
    /// ONNX Runtime intra-op threads (the server shares its cores with the simulator and the MCP
    /// loop, so not all of them).
    pub intra_op_threads: usize,
}

impl OnnxDetectorParams {
    /// Paper and platform defaults for `model_path`.
    pub fn new(model_path: impl Into<PathBuf>) -> OnnxDetectorParams {
        OnnxDetectorParams {
            model_path: model_path.into(),
            expect_layout: None,
            input_size_px: 640,
            nms_iou: 0.5,
            ort_library: None,
            intra_op_threads: 2,
        }
    }
}

/// A detector over an ONNX model.
pub struct OnnxDetector {
    session: Session,
    layout: Layout,
    input_names: Vec<String>,
    name: String,
    /// A closed model's classes (empty for an open one).
    model_classes: Vec<String>,
    /// Which of `model_classes` the vocabulary admits.
    admitted: Vec<bool>,
    /// An open model's vocabulary and its normalised embeddings.
    open_classes: Vec<String>,
    open_embeddings: Vec<Vec<f32>>,
    embedder: Option<Box<dyn ClassEmbedder>>,
    nms_iou: f64,
}

impl OnnxDetector {
    /// Load the runtime (once per process) and the model, and recognise its layout. An open
    /// model needs an `embedder`; its vocabulary starts empty (call `set_vocabulary`).
    pub fn open(
        params: &OnnxDetectorParams,
        embedder: Option<Box<dyn ClassEmbedder>>,
    ) -> Result<OnnxDetector, DetectorError> {
        let path = &params.model_path;
        let session =
            runtime::session(params.ort_library.as_deref(), path, params.intra_op_threads)?;
        let inputs = tensor_infos(session.inputs());
        let outputs = tensor_infos(session.outputs());

        // Closed-vocabulary names: sidecar, else ultralytics metadata, else (NanoDet) COCO.
        let sidecar = sidecar_names(path).map_err(DetectorError::Model)?;
        let metadata_names = session
            .metadata()
            .ok()
            .and_then(|m| m.custom("names"))
            .map(|text| parse_names(&text))
            .transpose()
            .map_err(|e| {
                DetectorError::Model(format!("{}: names metadata: {e}", path.display()))
            })?;
        let names: Option<Vec<String>> =
            sidecar.as_ref().map(|(_, n)| n.clone()).or(metadata_names);
        let expected_classes = names.as_ref().map_or(COCO_CLASSES.len(), Vec::len);
        let layout = classify(&inputs, &outputs, params.input_size_px, expected_classes)
            .map_err(|e| DetectorError::Layout(format!("{}: {e}", path.display())))?;
        if let Some(want) = params.expect_layout
            && want != layout.kind()
        {
            return Err(DetectorError::Layout(format!(
                "{}: configured layout {} but the model is {}",
                path.display(),
                want.as_str(),
                layout.kind().as_str()
            )));
        }
        let model_classes: Vec<String> = match &layout {
            Layout::NanoDet { .. } => {
                names.unwrap_or_else(|| COCO_CLASSES.iter().map(|s| s.to_string()).collect())
            }
            Layout::YoloBaked { num_classes, .. } => {
                let Some(names) = names else {
                    return Err(DetectorError::Layout(format!(
                        "{}: a YOLO model with baked classes but no class names: expected the \
                         `names` metadata ultralytics writes, or a sidecar {}",
                        path.display(),
                        path.with_extension("names.json").display()
                    )));
                };
                if num_classes.is_some_and(|k| k != names.len()) {
                    return Err(DetectorError::Layout(format!(
                        "{}: the output has {} classes but {} names were found",
                        path.display(),
                        num_classes.unwrap_or(0),
                        names.len()
                    )));
                }
                names
            }
            Layout::YoloText { .. } => {
                if embedder.is_none() {
                    return Err(DetectorError::Layout(format!(
                        "{}: the model takes text embeddings ({}), so it needs a class embedder \
                         (a text encoder) to turn the vocabulary into them",
                        path.display(),
                        inputs
                            .iter()
                            .map(ToString::to_string)
                            .collect::<Vec<_>>()
                            .join("; ")
                    )));
                }
                Vec::new()
            }
        };
        let short = path
            .file_stem()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        tracing::info!(model = %path.display(), layout = layout.kind().as_str(),
            classes = model_classes.len(), "ONNX detector loaded");
        Ok(OnnxDetector {
            admitted: vec![true; model_classes.len()],
            input_names: inputs.into_iter().map(|t| t.name).collect(),
            name: format!("onnx:{short}"),
            session,
            layout,
            model_classes,
            open_classes: Vec::new(),
            open_embeddings: Vec::new(),
            embedder,
            nms_iou: params.nms_iou,
        })
    }

    /// The recognised layout.
    pub fn layout(&self) -> &Layout {
        &self.layout
    }

    /// Every class a closed model can report (empty for an open model).
    pub fn model_classes(&self) -> &[String] {
        &self.model_classes
    }

    /// Run with the named inputs; every output copied out as (shape, data).
    fn run(
        &mut self,
        feeds: Vec<(String, Vec<usize>, &[f32])>,
    ) -> Result<Vec<OutputTensor>, DetectorError> {
        Ok(runtime::run_f32(&mut self.session, feeds)?
            .into_iter()
            .map(|(_, t)| t)
            .collect())
    }

    fn output_len_check(
        shape: &[i64],
        data: &[f32],
        want_rank: usize,
    ) -> Result<(), DetectorError> {
        let elements: i64 = shape.iter().product();
        if shape.len() != want_rank || elements < 0 || elements as usize != data.len() {
            return Err(DetectorError::Inference(format!(
                "output of shape {shape:?} with {} values",
                data.len()
            )));
        }
        Ok(())
    }

    fn detect_nanodet(&mut self, image: &Image) -> Result<Anchors, DetectorError> {
        let Layout::NanoDet {
            image_input,
            input_w,
            input_h,
            num_classes,
            bins,
            levels,
        } = self.layout.clone()
        else {
            return Err(DetectorError::Layout("not a NanoDet layout".into()));
        };
        let data = nanodet_tensor(image, input_w, input_h);
        let feeds = vec![(
            self.input_names[image_input].clone(),
            vec![1, 3, input_h as usize, input_w as usize],
            &data[..],
        )];
        let outputs = self.run(feeds)?;
        let mut views = Vec::with_capacity(levels.len());
        for level in &levels {
            let (Some((cs, cls)), Some((bs, bx))) = (
                outputs.get(level.class_output),
                outputs.get(level.box_output),
            ) else {
                return Err(DetectorError::Inference("an output is missing".into()));
            };
            Self::output_len_check(cs, cls, 3)?;
            Self::output_len_check(bs, bx, 3)?;
            if cls.len() != level.anchors * num_classes || bx.len() != level.anchors * 4 * bins {
                return Err(DetectorError::Inference(format!(
                    "level at stride {} gave {cs:?} and {bs:?}",
                    level.stride_px
                )));
            }
            views.push(NanoLevel {
                stride_px: level.stride_px,
                grid_w: level.grid_w,
                classes: cls,
                boxes: bx,
            });
        }
        Ok(decode::nanodet(
            &views,
            num_classes,
            bins,
            input_w,
            input_h,
            image.width,
            image.height,
        ))
    }

    /// Anchors of one ultralytics head: `[1, 4 + K, N]`; `keep` score rows are read.
    fn yolo_anchors(
        output: &OutputTensor,
        keep: usize,
        letterbox: &super::preprocess::Letterbox,
    ) -> Result<(Vec<[f64; 4]>, Vec<f32>), DetectorError> {
        let (shape, data) = output;
        Self::output_len_check(shape, data, 3)?;
        let (rows, anchors) = (shape[1] as usize, shape[2] as usize);
        if rows < 4 + keep {
            return Err(DetectorError::Inference(format!(
                "output {shape:?} has {} class rows, {keep} expected",
                rows.saturating_sub(4)
            )));
        }
        Ok((
            decode::yolo_boxes(data, anchors, letterbox),
            decode::yolo_scores(data, anchors, keep).to_vec(),
        ))
    }

    fn detect_yolo_baked(&mut self, image: &Image) -> Result<Anchors, DetectorError> {
        let Layout::YoloBaked {
            image_input,
            input_w,
            input_h,
            ..
        } = self.layout
        else {
            return Err(DetectorError::Layout("not a YOLO layout".into()));
        };
        let (data, lb) = letterbox_tensor(image, input_w, input_h);
        let feeds = vec![(
            self.input_names[image_input].clone(),
            vec![1, 3, input_h as usize, input_w as usize],
            &data[..],
        )];
        let outputs = self.run(feeds)?;
        let Some(head) = outputs.first() else {
            return Err(DetectorError::Inference("no output".into()));
        };
        let classes = self.model_classes.len();
        let (boxes, scores) = Self::yolo_anchors(head, classes, &lb)?;
        Ok(Anchors {
            boxes,
            scores,
            classes,
        })
    }

    fn detect_yolo_text(&mut self, image: &Image) -> Result<Anchors, DetectorError> {
        let Layout::YoloText {
            image_input,
            text_input,
            input_w,
            input_h,
            classes_per_run,
            ..
        } = self.layout
        else {
            return Err(DetectorError::Layout("not a YOLO text layout".into()));
        };
        let total = self.open_classes.len();
        if total == 0 {
            return Ok(Anchors {
                boxes: Vec::new(),
                scores: Vec::new(),
                classes: 0,
            });
        }
        let dim = self.open_embeddings.first().map_or(0, Vec::len);
        let per_run = classes_per_run.unwrap_or(total);
        let (data, lb) = letterbox_tensor(image, input_w, input_h);
        let mut boxes: Vec<[f64; 4]> = Vec::new();
        let mut scores: Vec<f32> = Vec::new();
        let chunks: Vec<Vec<Vec<f32>>> = self
            .open_embeddings
            .chunks(per_run)
            .map(<[Vec<f32>]>::to_vec)
            .collect();
        for chunk in chunks {
            // Padding rows (zeros) of a static K are run but never read.
            let mut feats = vec![0f32; per_run * dim];
            for (i, e) in chunk.iter().enumerate() {
                feats[i * dim..(i + 1) * dim].copy_from_slice(e);
            }
            let feeds = vec![
                (
                    self.input_names[image_input].clone(),
                    vec![1, 3, input_h as usize, input_w as usize],
                    &data[..],
                ),
                (
                    self.input_names[text_input].clone(),
                    vec![1, per_run, dim],
                    &feats[..],
                ),
            ];
            let outputs = self.run(feeds)?;
            let Some(head) = outputs.first() else {
                return Err(DetectorError::Inference("no output".into()));
            };
            let (b, s) = Self::yolo_anchors(head, chunk.len(), &lb)?;
            if boxes.is_empty() {
                boxes = b;
            } else if b.len() != boxes.len() {
                return Err(DetectorError::Inference(
                    "runs over the same image gave different anchor counts".into(),
                ));
            }
            scores.extend_from_slice(&s);
        }
        Ok(Anchors {
            boxes,
            scores,
            classes: total,
        })
    }

    fn labels(&self) -> &[String] {
        match self.layout {
            Layout::YoloText { .. } => &self.open_classes,
            _ => &self.model_classes,
        }
    }
}

fn l2_normalised(mut v: Vec<f32>) -> Vec<f32> {
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if norm > 0.0 {
        v.iter_mut().for_each(|x| *x /= norm);
    }
    v
}

impl Detector for OnnxDetector {
    fn name(&self) -> &str {
        &self.name
    }

    fn vocabulary(&self) -> Vec<String> {
        match self.layout {
            Layout::YoloText { .. } => self.open_classes.clone(),
            _ => self
                .model_classes
                .iter()
                .zip(&self.admitted)
                .filter(|(_, a)| **a)
                .map(|(c, _)| c.clone())
                .collect(),
        }
    }

    fn vocabulary_fixed(&self) -> bool {
        !matches!(self.layout, Layout::YoloText { .. })
    }

    fn set_vocabulary(&mut self, classes: &[String]) -> Result<(), DetectorError> {
        if let Layout::YoloText { embed_dim, .. } = self.layout {
            let Some(embedder) = self.embedder.as_ref() else {
                return Err(DetectorError::Layout("no class embedder".into()));
            };
            let mut names: Vec<String> = Vec::new();
            let mut embeddings = Vec::new();
            for c in classes {
                let name = display_name(c);
                if names.iter().any(|n| same_class(n, &name)) {
                    continue;
                }
                let e = embedder
                    .embed(&name)
                    .map_err(|e| DetectorError::Inference(format!("{}: {e}", embedder.name())))?;
                let want = embed_dim.or(embeddings.first().map(Vec::len));
                if e.is_empty() || want.is_some_and(|d| d != e.len()) {
                    return Err(DetectorError::Inference(format!(
                        "{} gave a {}-dimensional embedding for {name:?}; the model takes {}",
                        embedder.name(),
                        e.len(),
                        want.map_or("a fixed size".to_string(), |d| d.to_string())
                    )));
                }
                names.push(name);
                embeddings.push(l2_normalised(e));
            }
            self.open_classes = names;
            self.open_embeddings = embeddings;
            return Ok(());
        }
        let missing: Vec<String> = classes
            .iter()
            .filter(|c| !self.model_classes.iter().any(|m| same_class(m, c)))
            .cloned()
            .collect();
        if !missing.is_empty() {
            return Err(DetectorError::VocabFixed(missing));
        }
        self.admitted = self
            .model_classes
            .iter()
            .map(|m| classes.iter().any(|c| same_class(m, c)))
            .collect();
        Ok(())
    }

    fn detect(
        &mut self,
        image: &Image,
        _stamp_ns: u64,
        min_score: f64,
    ) -> Result<Vec<Detection>, DetectorError> {
        check_rgb8(image)?;
        let anchors = match self.layout {
            Layout::NanoDet { .. } => self.detect_nanodet(image)?,
            Layout::YoloBaked { .. } => self.detect_yolo_baked(image)?,
            Layout::YoloText { .. } => self.detect_yolo_text(image)?,
        };
        let admit: Vec<bool> = match self.layout {
            Layout::YoloText { .. } => vec![true; anchors.classes],
            _ => self.admitted.clone(),
        };
        let kept = decode::select(
            &anchors,
            &admit,
            min_score,
            self.nms_iou,
            image.width as f64,
            image.height as f64,
        );
        let labels = self.labels();
        Ok(kept
            .into_iter()
            .filter_map(|k| {
                labels.get(k.class).map(|label| Detection {
                    label: label.clone(),
                    score: k.score,
                    bbox_px: k.bbox_px,
                    mask: None,
                })
            })
            .collect())
    }
}

/// NanoDet inference on four 416x416 faces, for `bench`.
#[derive(Debug, Clone, PartialEq)]
pub struct NanodetBench {
    /// Median wall time of one pass over the four faces (preprocess, inference, decode), ms.
    pub four_faces_median_ms: f64,
    /// The fastest pass, ms.
    pub four_faces_min_ms: f64,
    pub repeats: usize,
    pub intra_op_threads: usize,
    /// Detections on the last pass (a sanity figure: the faces are crops of a photograph).
    pub detections_last_pass: usize,
}

/// Time NanoDet on four 416x416 faces cut from `photo` (RGB8; tiled or resized to cover 832x832),
/// `repeats` passes after one warm-up pass, at the paper's floor 0.4.
pub fn bench_nanodet(
    params: &OnnxDetectorParams,
    photo: &Image,
    repeats: usize,
) -> Result<NanodetBench, DetectorError> {
    const FACE_PX: u32 = 416;
    let mut detector = OnnxDetector::open(params, None)?;
    if detector.layout.kind() != LayoutKind::NanoDet {
        return Err(DetectorError::Layout(format!(
            "bench_nanodet needs a NanoDet model, got {}",
            detector.layout.kind().as_str()
        )));
    }
    // Four faces: the photo resized to 832x832 and cut in quadrants, so every face has content.
    let big = super::preprocess::resize_rgb(photo, 2 * FACE_PX, 2 * FACE_PX);
    let faces: Vec<Image> = (0..4)
        .map(|q| {
            let (ox, oy) = ((q % 2) * FACE_PX, (q / 2) * FACE_PX);
            let mut rgb = Vec::with_capacity((FACE_PX * FACE_PX * 3) as usize);
            for y in 0..FACE_PX {
                let row = ((oy + y) * 2 * FACE_PX + ox) as usize * 3;
                rgb.extend(
                    big[row..row + FACE_PX as usize * 3]
                        .iter()
                        .map(|v| v.round().clamp(0.0, 255.0) as u8),
                );
            }
            Image {
                width: FACE_PX,
                height: FACE_PX,
                rgb,
            }
        })
        .collect();
    let mut times_ms = Vec::with_capacity(repeats);
    let mut detections_last_pass = 0;
    for pass in 0..=repeats {
        let start = Instant::now();
        let mut found = 0;
        for face in &faces {
            found += detector.detect(face, 0, 0.4)?.len();
        }
        let ms = start.elapsed().as_secs_f64() * 1e3;
        if pass > 0 {
            times_ms.push(ms);
        }
        detections_last_pass = found;
    }
    times_ms.sort_by(f64::total_cmp);
    Ok(NanodetBench {
        four_faces_median_ms: times_ms
            .get(times_ms.len() / 2)
            .copied()
            .unwrap_or(f64::NAN),
        four_faces_min_ms: times_ms.first().copied().unwrap_or(f64::NAN),
        repeats,
        intra_op_threads: params.intra_op_threads,
        detections_last_pass,
    })
}
