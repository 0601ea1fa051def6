//! The server's configuration: every threshold a named field holding the paper's (or the
//! platform's) value as its default. Loaded from a TOML file (`serve --config FILE`); absent fields
//! keep their defaults, unknown fields are an error. `serve --help` prints [`Config::help_text`].
//!
//! Environment variables are used only for secrets (the VLM API key, named by `vlm.api_key_env`)
//! and standard ones (`ROS_DOMAIN_ID`), never as hidden configuration.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::geometry::camera::CAMERA_OFFSET_Z_M;
use crate::perception::faces::FaceFormat as ClientFaceFormat;
use crate::perception::lift::LiftParams;
use crate::perception::matcher::MatcherSettings;
use crate::perception::matcher::lexical::LexicalParams;
use crate::perception::matcher::minilm::MiniLmParams;
use crate::perception::onnx::layout::LayoutKind;
use crate::perception::onnx::{OnnxDetectorParams, SamParams, SamResize};
use crate::perception::vlm_client::{VlmConfig, VlmDialect as ClientDialect};
use crate::world::graph::FusionParams;

/// Which HTTP dialect the VLM speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VlmDialect {
    /// OpenAI-compatible chat completions (OpenAI, vLLM, Ollama, llama.cpp servers).
    Openai,
    /// Anthropic messages.
    Anthropic,
}

/// Image encoding of the faces sent to the VLM.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaceFormat {
    Png,
    Jpeg,
}

/// `[vlm]`: the grounding model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct VlmSection {
    pub dialect: VlmDialect,
    /// e.g. `http://127.0.0.1:8000/v1` (OpenAI dialect) or `https://api.anthropic.com` (Anthropic).
    /// Ignored by `serve --sim`, which starts the simulated VLM on loopback.
    pub base_url: String,
    pub model: String,
    /// Name of the environment variable that holds the API key (the key is never logged).
    pub api_key_env: Option<String>,
    pub timeout_s: f64,
    /// Retries after a timeout, a connection error, 429 or 5xx (never after another 4xx).
    pub max_retries: u32,
    pub face_format: FaceFormat,
    pub jpeg_quality: u8,
    pub max_tokens: u32,
}

impl VlmSection {
    /// The HTTP client's configuration for a server at `base_url`.
    pub fn client_config(&self, base_url: &str) -> VlmConfig {
        let dialect = match self.dialect {
            VlmDialect::Openai => ClientDialect::OpenAiChat,
            VlmDialect::Anthropic => ClientDialect::AnthropicMessages,
        };
        let mut c = VlmConfig::new(dialect, base_url, self.model.clone());
        c.api_key_env = self.api_key_env.clone();
        c.timeout = std::time::Duration::from_secs_f64(self.timeout_s.max(0.001));
        c.max_retries = self.max_retries;
        c.image_format = match self.face_format {
            FaceFormat::Png => ClientFaceFormat::Png,
            FaceFormat::Jpeg => ClientFaceFormat::Jpeg {
                quality: self.jpeg_quality,
            },
        };
        c.max_tokens = self.max_tokens;
        c
    }
}

impl Default for VlmSection {
    fn default() -> Self {
        Self {
            dialect: VlmDialect::Openai,
            base_url: "http://127.0.0.1:8000/v1".into(),
            model: "qwen2.5-vl-7b-instruct".into(),
            api_key_env: None,
            timeout_s: 60.0,
            max_retries: 2,
            face_format: FaceFormat::Png,
            jpeg_quality: 90,
            max_tokens: 1024,
        }
    }
}

/// `[faces]`: how the panorama is unwrapped for `ground`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FacesSection {
    /// Gnomonic faces at equal spacing, the first facing forward (the paper: four).
    pub count: u32,
    /// Field of view of each face; above 360/count the faces overlap.
    pub fov_deg: f64,
    pub size_px: u32,
}

impl Default for FacesSection {
    fn default() -> Self {
        Self {
            count: 4,
            fov_deg: 110.0,
            size_px: 640,
        }
    }
}

/// `[lift]`: ground -> lift -> gate (see `perception::lift`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiftSection {
    pub cone_half_angle_deg: f64,
    pub min_cone_returns: usize,
    /// The elevation-floor gate: the lidar's lowest ring (VLP-16: -15 degrees).
    pub elevation_floor_deg: f64,
    pub size_slack: f64,
    pub max_range_m: f64,
    pub depth_window_m: f64,
    pub surface_gap_m: f64,
    /// Height of the camera above the lidar (challenge: `cameraOffsetZ` 0.235 m).
    pub camera_offset_z_m: f64,
    /// Height of the lidar above the floor (challenge: `vehicleHeight` 0.75 m).
    pub sensor_height_m: f64,
}

impl Default for LiftSection {
    fn default() -> Self {
        let p = LiftParams::default();
        Self {
            cone_half_angle_deg: p.cone_half_angle_rad.to_degrees(),
            min_cone_returns: p.min_cone_returns,
            elevation_floor_deg: p.elevation_floor_rad.to_degrees(),
            size_slack: p.size_slack,
            max_range_m: p.max_range_m,
            depth_window_m: p.depth_window_m,
            surface_gap_m: p.surface_gap_m,
            camera_offset_z_m: CAMERA_OFFSET_Z_M,
            sensor_height_m: p.sensor_height_m,
        }
    }
}

impl LiftSection {
    pub fn params(&self) -> LiftParams {
        LiftParams {
            cone_half_angle_rad: self.cone_half_angle_deg.to_radians(),
            min_cone_returns: self.min_cone_returns,
            elevation_floor_rad: self.elevation_floor_deg.to_radians(),
            size_slack: self.size_slack,
            max_range_m: self.max_range_m,
            depth_window_m: self.depth_window_m,
            surface_gap_m: self.surface_gap_m,
            sensor_height_m: self.sensor_height_m,
            ..LiftParams::default()
        }
    }
}

/// `[graph]`: fusion of observations into records.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GraphSection {
    /// An observation joins a record it overlaps by this 3D IoU (ConceptGraphs-style, 0.1) ...
    pub min_iou: f64,
    /// ... or whose centroid lies within this (m).
    pub max_centroid_m: f64,
    /// Supporting points: voxel edge (m) and cap.
    pub support_voxel_m: f64,
    pub max_support_points: usize,
    /// A record's box spans these quantiles of its support, not its extremes (0.02).
    pub trim_fraction: f64,
    /// Supports smaller than this are fitted by their extremes.
    pub min_trim_points: usize,
    /// Same-label parts this close (m) join when the joined box fits the class's size prior ...
    pub merge_gap_m: f64,
    /// ... and their heights overlap by this fraction of the shorter (0.5: a TV on its cabinet
    /// only touches it).
    pub merge_min_height_overlap: f64,
    /// Pooled supports may exceed the class's largest size or depth cap by at most this (m).
    pub size_tolerance_m: f64,
}

impl Default for GraphSection {
    fn default() -> Self {
        let p = FusionParams::default();
        Self {
            min_iou: p.min_iou,
            max_centroid_m: p.max_centroid_m,
            support_voxel_m: p.support_voxel_m,
            max_support_points: p.max_support_points,
            trim_fraction: p.trim_fraction,
            min_trim_points: p.min_trim_points,
            merge_gap_m: p.merge_gap_m,
            merge_min_height_overlap: p.merge_min_height_overlap,
            size_tolerance_m: p.size_tolerance_m,
        }
    }
}

impl GraphSection {
    pub fn params(&self) -> FusionParams {
        FusionParams {
            min_iou: self.min_iou,
            max_centroid_m: self.max_centroid_m,
            support_voxel_m: self.support_voxel_m,
            max_support_points: self.max_support_points,
            trim_fraction: self.trim_fraction,
            min_trim_points: self.min_trim_points,
            merge_gap_m: self.merge_gap_m,
            merge_min_height_overlap: self.merge_min_height_overlap,
            size_tolerance_m: self.size_tolerance_m,
            ..FusionParams::default()
        }
    }
}

/// `[drive]`: motion and arrival.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriveSection {
    /// Arrival: footprint distance from the sensor to the object (the paper's tolerance, 1.25 m).
    pub arrival_tolerance_m: f64,
    /// `stalled` when the robot made less than `stall_progress_m` in `stall_window_s`.
    pub stall_window_s: f64,
    pub stall_progress_m: f64,
    /// `moved` when a drive has used this much platform time without arriving.
    pub step_budget_s: f64,
    /// How often a drive checks odometry (platform time).
    pub poll_s: f64,
    /// An unmeasured handle: step this far along its bearing.
    pub unmeasured_step_m: f64,
    /// Arrival at a point (a passage's midpoint), metres.
    pub point_tolerance_m: f64,
    /// Inside the tolerance, let the robot settle this long at most (or to half the tolerance, or
    /// until it rests), so it ends where its controller parks it rather than at the boundary.
    pub settle_s: f64,
}

impl Default for DriveSection {
    fn default() -> Self {
        Self {
            arrival_tolerance_m: 1.25,
            stall_window_s: 8.0,
            stall_progress_m: 0.1,
            step_budget_s: 90.0,
            poll_s: 0.1,
            unmeasured_step_m: 1.5,
            point_tolerance_m: 0.5,
            settle_s: 3.0,
        }
    }
}

/// `[geometry]`: the metric definitions' widths.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct GeometrySection {
    /// "Avoid the path between A and B": the passage widened by this on each side.
    pub corridor_half_width_m: f64,
    /// "Avoid the path near X": X's footprint grown by this.
    pub near_margin_m: f64,
    /// `between`: how far from the passage's middle a traversable point may be.
    pub midpoint_search_m: f64,
}

impl Default for GeometrySection {
    fn default() -> Self {
        Self {
            corridor_half_width_m: 0.5,
            near_margin_m: 1.0,
            midpoint_search_m: 2.5,
        }
    }
}

/// `[output]`: what results carry besides their structured content.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputSection {
    /// Attach the relevant camera face to `ground` and motion results as image content.
    pub attach_images: bool,
    pub thumbnail_px: u32,
    pub thumbnail_jpeg_quality: u8,
}

impl Default for OutputSection {
    fn default() -> Self {
        Self {
            attach_images: true,
            thumbnail_px: 384,
            thumbnail_jpeg_quality: 70,
        }
    }
}

/// `[matcher]`: how phrases meet detector classes (the label matcher).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MatcherSection {
    /// all-MiniLM-L6-v2 int8 ONNX file; absent: `$EMBODIED_NAV_MINILM_MODEL` (set by
    /// `scripts/fetch_models.sh`, the project's standard variable), else the lexical matcher.
    pub model_path: Option<String>,
    /// Its `tokenizer.json`; absent: `$EMBODIED_NAV_MINILM_TOKENIZER`.
    pub tokenizer_path: Option<String>,
    /// MiniLM: same class at and above this cosine (0.7; see `MiniLmParams::threshold`).
    pub minilm_threshold: f64,
    /// MiniLM: tokens kept per phrase (32).
    pub minilm_max_tokens: usize,
    /// Lexical fallback: same class at and above this (0.85: a head-noun match, 0.9, passes).
    pub lexical_threshold: f64,
}

impl Default for MatcherSection {
    fn default() -> Self {
        let (m, l) = (MiniLmParams::default(), LexicalParams::default());
        Self {
            model_path: None,
            tokenizer_path: None,
            minilm_threshold: m.threshold,
            minilm_max_tokens: m.max_tokens,
            lexical_threshold: l.threshold,
        }
    }
}

impl MatcherSection {
    /// What `perception::matcher::matcher_from_env` takes.
    pub fn settings(&self) -> MatcherSettings {
        MatcherSettings {
            model_path: self.model_path.as_ref().map(Into::into),
            tokenizer_path: self.tokenizer_path.as_ref().map(Into::into),
            ort_library: None,
            minilm: MiniLmParams {
                threshold: self.minilm_threshold,
                max_tokens: self.minilm_max_tokens,
            },
            lexical: LexicalParams {
                threshold: self.lexical_threshold,
                ..LexicalParams::default()
            },
        }
    }
}

/// Which layout `[detector] model` must have (`auto`: whatever its inputs and outputs show).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DetectorLayoutChoice {
    #[default]
    Auto,
    Nanodet,
    YoloBaked,
    YoloText,
}

/// `[detector]`: the ONNX open-vocabulary detector (see `perception::onnx`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DetectorSection {
    /// The ONNX model (a YOLO-World export, or NanoDet-m); unset: no ONNX detector.
    pub model: Option<PathBuf>,
    /// The layout the model must have; `auto` recognises it from its inputs and outputs.
    pub layout: DetectorLayoutChoice,
    /// Input side (px) for a model whose input size is dynamic (YOLO-World exports: 640).
    pub input_size_px: u32,
    /// Per-class NMS IoU (paper: 0.5).
    pub nms_iou: f64,
    /// `libonnxruntime.so` (from the PyPI onnxruntime wheel); unset: `$EMBODIED_NAV_ORT_LIB`.
    pub ort_library: Option<PathBuf>,
    /// ONNX Runtime intra-op threads: 2, so inference leaves the simulator and the MCP loop cores.
    pub intra_op_threads: usize,
}

impl Default for DetectorSection {
    fn default() -> Self {
        Self {
            model: None,
            layout: DetectorLayoutChoice::Auto,
            input_size_px: 640,
            nms_iou: 0.5,
            ort_library: None,
            intra_op_threads: 2,
        }
    }
}

impl DetectorSection {
    /// The detector's parameters, when a model is configured.
    pub fn onnx_params(&self) -> Option<OnnxDetectorParams> {
        let model = self.model.as_ref()?;
        Some(OnnxDetectorParams {
            model_path: model.clone(),
            expect_layout: match self.layout {
                DetectorLayoutChoice::Auto => None,
                DetectorLayoutChoice::Nanodet => Some(LayoutKind::NanoDet),
                DetectorLayoutChoice::YoloBaked => Some(LayoutKind::YoloBaked),
                DetectorLayoutChoice::YoloText => Some(LayoutKind::YoloText),
            },
            input_size_px: self.input_size_px,
            nms_iou: self.nms_iou,
            ort_library: self.ort_library.clone(),
            intra_op_threads: self.intra_op_threads,
        })
    }
}

/// How `[segmenter]` puts the image into the encoder's square input.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum SegmenterResizeChoice {
    /// SAM 1's longest side when the decoder takes `orig_im_size`, else SAM 2's stretch.
    #[default]
    Auto,
    LongestSide,
    Stretch,
}

/// `[segmenter]`: the optional segmentation stage (issue #5 item 1), a SAM-style ONNX encoder and
/// decoder pair (`perception::onnx::sam`). Unset: detections without a mask are lifted through
/// their box eroded by `[perception] box_erode_fraction`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SegmenterSection {
    /// The image encoder (e.g. SAM's `vit_b` encoder exported to ONNX).
    pub encoder: Option<PathBuf>,
    /// The prompt decoder (segment-anything's `export_onnx_model.py` output, or a SAM 2 decoder).
    pub decoder: Option<PathBuf>,
    pub resize: SegmenterResizeChoice,
    /// Encoder input side for a model whose input size is dynamic (SAM: 1024).
    pub input_size_px: u32,
    /// Logit above which a pixel is the object (SAM's `mask_threshold`: 0).
    pub mask_threshold: f64,
    /// A mask covering less of its box than this is no object: the box is eroded instead.
    pub min_box_fraction: f64,
    /// `libonnxruntime.so`; unset: `[detector] ort_library`, else `$EMBODIED_NAV_ORT_LIB`.
    pub ort_library: Option<PathBuf>,
    /// ONNX Runtime intra-op threads (2, as the detector's).
    pub intra_op_threads: usize,
}

impl Default for SegmenterSection {
    fn default() -> Self {
        Self {
            encoder: None,
            decoder: None,
            resize: SegmenterResizeChoice::Auto,
            input_size_px: 1024,
            mask_threshold: 0.0,
            min_box_fraction: 0.05,
            ort_library: None,
            intra_op_threads: 2,
        }
    }
}

impl SegmenterSection {
    /// The segmenter's parameters: `None` when neither model is named, an error when only one is.
    pub fn sam_params(
        &self,
        detector_ort_library: Option<&Path>,
    ) -> Result<Option<SamParams>, String> {
        let (encoder, decoder) = match (&self.encoder, &self.decoder) {
            (None, None) => return Ok(None),
            (Some(e), Some(d)) => (e.clone(), d.clone()),
            _ => {
                return Err(
                    "[segmenter] needs both encoder and decoder (a SAM-style pair), or neither"
                        .into(),
                );
            }
        };
        Ok(Some(SamParams {
            resize: match self.resize {
                SegmenterResizeChoice::Auto => SamResize::Auto,
                SegmenterResizeChoice::LongestSide => SamResize::LongestSide,
                SegmenterResizeChoice::Stretch => SamResize::Stretch,
            },
            input_size_px: self.input_size_px,
            mask_threshold: self.mask_threshold,
            min_box_fraction: self.min_box_fraction,
            ort_library: self
                .ort_library
                .clone()
                .or_else(|| detector_ort_library.map(Path::to_path_buf)),
            intra_op_threads: self.intra_op_threads,
            ..SamParams::new(encoder, decoder)
        }))
    }
}

/// `[explore]`: frontier exploration (issue #6 item 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExploreSection {
    /// Coverage grid cell edge (m).
    pub cell_m: f64,
    /// A cell within this distance of a pose on the path, in line of sight, counts as seen (m):
    /// issue #6's coverage criterion.
    pub view_range_m: f64,
    /// Terrain returns between these heights above ground block the sensor-height (0.75 m) line of
    /// sight (m).
    pub occluder_min_m: f64,
    pub occluder_max_m: f64,
    /// Frontier clusters of fewer cells are ignored.
    pub frontier_min_cells: usize,
    /// Legs of a path to a frontier (m): the converter re-plans within 2.5 m of the robot.
    pub leg_m: f64,
    /// Added to each path length when scoring gain over travel (m).
    pub travel_cost_offset_m: f64,
    /// A frontier expected to add less seen area is not worth visiting (m^2).
    pub min_gain_m2: f64,
    /// Frontier visits per explore call (the step budget).
    pub max_steps: u32,
    /// Platform time one explore call may use (s).
    pub call_budget_s: f64,
    /// Coverage plateau: the call stops when the last visit added less than this (m^2).
    pub plateau_gain_m2: f64,
    /// Refresh the coverage after moving this far (m): the camera and lidar see all round.
    pub observe_step_m: f64,
    /// Arrival at an intermediate leg of a path (m): the next leg is sent from this close.
    pub leg_tolerance_m: f64,
}

impl Default for ExploreSection {
    fn default() -> Self {
        Self {
            cell_m: 0.25,
            view_range_m: 5.0,
            occluder_min_m: 0.5,
            occluder_max_m: 1.0,
            frontier_min_cells: 3,
            leg_m: 2.5,
            travel_cost_offset_m: 1.0,
            min_gain_m2: 1.0,
            max_steps: 3,
            call_budget_s: 120.0,
            plateau_gain_m2: 0.5,
            observe_step_m: 0.25,
            leg_tolerance_m: 1.0,
        }
    }
}

impl ExploreSection {
    pub fn params(&self) -> crate::motion::explore::ExploreParams {
        crate::motion::explore::ExploreParams {
            cell_m: self.cell_m,
            view_range_m: self.view_range_m,
            occluder_min_m: self.occluder_min_m,
            occluder_max_m: self.occluder_max_m,
            frontier_min_cells: self.frontier_min_cells,
            leg_m: self.leg_m,
            travel_cost_offset_m: self.travel_cost_offset_m,
            min_gain_m2: self.min_gain_m2,
            ..Default::default()
        }
    }
}

/// `[orbit]`: the arc of viewpoints round an object (issue #6 item 5).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OrbitSection {
    /// Viewpoints on the full circle, the robot's own included.
    pub count: usize,
    /// Distance of the viewpoints from the object's centre (m).
    pub radius_m: f64,
    /// At least this far from the footprint (m).
    pub min_clearance_m: f64,
    /// A viewpoint is skipped when the controller model predicts a rest farther than this from it
    /// (m).
    pub max_predicted_error_m: f64,
    /// Arrival at a viewpoint (m).
    pub viewpoint_tolerance_m: f64,
    /// A viewpoint off the traversable area moves to the nearest traversable point within this (m).
    pub viewpoint_search_m: f64,
}

impl Default for OrbitSection {
    fn default() -> Self {
        Self {
            count: 6,
            radius_m: 2.0,
            min_clearance_m: 0.8,
            max_predicted_error_m: 1.0,
            viewpoint_tolerance_m: 0.6,
            viewpoint_search_m: 1.2,
        }
    }
}

impl OrbitSection {
    pub fn params(&self) -> crate::motion::orbit::OrbitParams {
        crate::motion::orbit::OrbitParams {
            count: self.count,
            radius_m: self.radius_m,
            min_clearance_m: self.min_clearance_m,
        }
    }
}

/// `[budget]`: time, in platform time since the question began (issue #6 item 6; the challenge's
/// rules: 10 minutes a question, navigation within 540 s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BudgetSection {
    /// The whole question (s): after it only `publish` is served.
    pub question_s: f64,
    /// After this, motion tools (drive_to, explore, orbit) refuse with `navigation_cutoff` (s).
    pub navigation_cutoff_s: f64,
    /// Platform time charged before every tool call, imitating the model's latency (s). Unset: 30 s
    /// on the simulator (the paper: about half a minute per step), 0 on a live robot.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub think_time_s: Option<f64>,
    /// Progress notifications: at most one per this much wall time (s).
    pub progress_interval_s: f64,
}

/// The simulator's think time when the configuration leaves it unset (the paper: ~30 s a step).
pub const SIM_THINK_TIME_S: f64 = 30.0;

impl Default for BudgetSection {
    fn default() -> Self {
        Self {
            question_s: 600.0,
            navigation_cutoff_s: 540.0,
            think_time_s: None,
            progress_interval_s: 2.0,
        }
    }
}

/// The whole configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    pub vlm: VlmSection,
    pub faces: FacesSection,
    pub lift: LiftSection,
    pub graph: GraphSection,
    pub drive: DriveSection,
    pub geometry: GeometrySection,
    pub output: OutputSection,
    pub motion: MotionSection,
    pub perception: PerceptionSection,
    pub matcher: MatcherSection,
    pub detector: DetectorSection,
    pub segmenter: SegmenterSection,
    pub explore: ExploreSection,
    pub orbit: OrbitSection,
    pub budget: BudgetSection,
}

/// Which controller model chooses the waypoints (an ablation arm is configuration, never a fork).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum ControllerArm {
    /// `CmuWaypointModel`: predict the challenge stack's resting place (the paper's full system).
    #[default]
    Cmu,
    /// `NullModel`: send the target itself (the paper's "w/o platform model" arm).
    Null,
}

/// `[motion]`: the controller model's platform facts and drive_to's search. Platform values are
/// quoted from cmu-platform.md section 2 (launch files of the challenge).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MotionSection {
    /// `cmu` or `null`.
    pub controller_model: ControllerArm,
    /// Converter: a waypoint farther than this from every traversable point is dropped, and within
    /// this distance of the robot the converter starts adjusting (`adjDisThre 5.0`).
    pub adj_dis_thre_m: f64,
    /// Converter: traversable points are searched this close to the robot (`searchDisThre 2.5`).
    pub search_dis_thre_m: f64,
    /// Converter: the adjusted target is pushed this far from the request (`extDis 0.2`).
    pub ext_dis_m: f64,
    /// Converter: reached within this distance of its target, then parks (`waypointXYRadius 0.15`).
    pub reach_m: f64,
    /// Where the robot comes to rest short of the converter's target along its approach: the
    /// follower stops `stopDisThre` 0.1 m before the path end and the reached latch is 0.15 m.
    pub rest_short_m: f64,
    /// Local planner: terrain points higher than this above the ground are obstacles
    /// (`obstacleHeightThre 0.15`).
    pub obstacle_height_m: f64,
    /// Terrain map: nothing higher than this above the ground reaches the planner (`maxRelZ 0.5`
    /// above the 0.75 m sensor).
    pub max_obstacle_height_m: f64,
    /// Sensor height above the ground (`vehicleHeight 0.75`).
    pub sensor_height_m: f64,
    /// Local planner: clearance of a path at `pathScale` 0.75 (0.45 x 0.75).
    pub clearance_m: f64,
    /// Local planner: clearance when squeezed to `minPathScale` 0.5 (0.45 x 0.5).
    pub squeezed_clearance_m: f64,
    /// Local planner: obstacles are considered this far (`adjacentRange 3.0`) ...
    pub path_range_m: f64,
    /// ... and, when no path is free, down to this range (`minPathRange 1.0`).
    pub min_path_range_m: f64,
    /// Rollout: a heading more than this off the goal bearing is never chosen (the planner
    /// evaluates its library in the rotations within `dirThre` 90 deg of the goal bearing).
    pub max_heading_deviation_deg: f64,
    /// Rollout: the planner's direction weight in its path score (`dirWeight 0.02`): paths
    /// ending 50 deg or more off the goal score nothing.
    pub dir_weight: f64,
    /// Rollout: distance moved per converter cycle (1.0 m/s at 5 Hz).
    pub rollout_step_m: f64,
    /// Rollout: at most this many cycles (a prediction that long says `unfinished`).
    pub rollout_max_steps: usize,
    /// Obstacle grid: cell edge (m).
    pub grid_step_m: f64,
    /// Obstacle grid: half edge of the square window around the robot (m).
    pub grid_half_extent_m: f64,
    /// Obstacle grid: a cell is an obstacle with this many returns in it (`pointPerPathThre 2`).
    pub grid_min_points: u32,
    /// Candidate search: ring distances beyond the object's footprint (m).
    pub ring_radii_m: Vec<f64>,
    /// Candidate search: waypoints per ring.
    pub ring_count: usize,
    /// Candidate search: grid spacing of the candidates around the object (m) ...
    pub candidate_grid_step_m: f64,
    /// ... over the footprint grown by this (m).
    pub candidate_grid_margin_m: f64,
    /// Candidate search: the footprint distance a good resting place has (reference trajectories
    /// end 0.5-1.0 m from object centres: cmu-platform.md 2.5).
    pub standoff_m: f64,
    /// Candidate search: the best this many candidates of the screen get a full rollout.
    pub rollout_count: usize,
    /// Candidate search: when no routed candidate is predicted to rest well (within the arrival
    /// tolerance, in view), this many more, the best by their goal alone (within
    /// `adj_dis_thre_m`), are rolled out as one waypoint from the pose, whatever the route field
    /// says: the field closes gaps the planner's sparser terrain voxels leave open (not a platform
    /// value). 2: the ablation's one null-only drive (a counter behind a 0.45 m gap) is then
    /// driven, 33-0 drive by drive; 0 turns the fallback off.
    pub direct_rollout_count: usize,
    /// Legs: no leg's waypoint lies farther than this along the route ("prefer intermediate
    /// waypoints within ~2-3 m along traversable points", cmu-platform.md 6.5).
    pub leg_length_m: f64,
    /// Legs: the next leg is sent once the robot is this close to the current leg's resting place.
    pub leg_switch_m: f64,
    /// Routing: the route keeps this far outside keep-outs (tracking error and the converter's
    /// 0.2 m push).
    pub keep_out_margin_m: f64,
    /// Routing: extra cost per metre driven within `clearance_m` x 2 of an obstacle.
    pub route_obstacle_cost: f64,
    /// drive_to: at most this many plans (a replan follows a leg that stalled or fell short).
    pub max_replans: usize,
    /// Rollout: the follower steers for the point this far along the chosen path
    /// (`lookAheadDis 0.5`).
    pub look_ahead_m: f64,
    /// Routing: a route may leave the traversable area by at most this (m). The area keeps the
    /// planner's 0.34 m clearance from every box (cmu-platform.md 2.2), so a wall is a band of
    /// at least 0.8 m without points, its middle more than 0.3 m from the area, seen or not;
    /// the area's own gaps (issue #15's conservative spots) are narrower than 0.6 m.
    pub route_max_off_area_m: f64,
    /// Goal poses: an obstacle between a resting place and the object hides it from the camera
    /// (0.985 m above the ground) when its returns reach this high, or the object's top if that
    /// is lower (m); such a resting place is a view from behind a wall, not a viewpoint.
    pub view_block_height_m: f64,
    /// Rollout: the planner re-plans on every terrain map and the converter cycles at this period
    /// (both 5 Hz: `frameRate 5.0`, one `/terrain_map` per registered scan), seconds.
    pub rollout_cycle_s: f64,
    /// Rollout: the follower's control period (its 100 Hz loop), seconds.
    pub follower_period_s: f64,
    /// Follower: yaw rate per radian of heading error (`yawRateGain 3.0`, `stopYawRateGain 3.0`).
    pub yaw_rate_gain: f64,
    /// Follower: yaw-rate limit (`maxYawRate 60.0`), degrees per second.
    pub max_yaw_rate_deg_s: f64,
    /// Follower: top speed while navigating (`maxSpeed 1.0` x `/speed` 1.0), m/s.
    pub max_speed_mps: f64,
    /// Follower: acceleration and deceleration (`maxAccel 1.5`), m/s^2.
    pub max_accel_mps2: f64,
    /// Follower: speed builds up only while the heading error is below this (`dirDiffThre 0.1`),
    /// radians: the robot turns in place until aligned.
    pub dir_diff_thre_rad: f64,
    /// Follower: ... and the look-ahead point is farther than this (`stopDisThre 0.1`), m.
    pub stop_dis_thre_m: f64,
    /// Follower: the speed scales down within this distance of the path's end
    /// (`slowDwnDisThre 0.75`), m.
    pub slow_dwn_dis_thre_m: f64,
    /// Follower: least time between forward and reverse driving (`switchTimeThre 1.0`,
    /// `twoWayDrive true`), seconds.
    pub switch_time_thre_s: f64,
    /// Rollout: a robot that moved less than `rollout_stall_m` in this long is dithering in
    /// front of clutter and predicted to stay about there (seconds; not a platform value: the
    /// platform retries for ever, so this only bounds the prediction).
    pub rollout_stall_s: f64,
    /// Rollout: see `rollout_stall_s` (m).
    pub rollout_stall_m: f64,
    /// Rollout: imitate the path follower between plans (turning in place, acceleration, two-way
    /// drive) rather than turning the robot to the chosen path at once and stepping
    /// `rollout_step_m` a cycle.
    pub rollout_follower_dynamics: bool,
    /// Rollout (kinematic): from rest the robot first turns in place, re-planning every cycle,
    /// until its look-ahead point lies within `dir_diff_thre_rad` (the follower builds no speed
    /// before), instead of driving off along the path chosen in its starting frame. On: it lifts
    /// the prediction draw from 89.99% to 91.42% of waypoints within 0.3 m.
    pub rollout_turn_from_rest: bool,
}

impl Default for MotionSection {
    fn default() -> Self {
        Self {
            controller_model: ControllerArm::Cmu,
            adj_dis_thre_m: 5.0,
            search_dis_thre_m: 2.5,
            ext_dis_m: 0.2,
            reach_m: 0.15,
            rest_short_m: 0.12,
            obstacle_height_m: 0.15,
            max_obstacle_height_m: 1.25,
            sensor_height_m: 0.75,
            clearance_m: 0.3375,
            squeezed_clearance_m: 0.225,
            path_range_m: 3.0,
            min_path_range_m: 1.0,
            max_heading_deviation_deg: 90.0,
            dir_weight: 0.02,
            rollout_step_m: 0.2,
            rollout_max_steps: 400,
            grid_step_m: 0.1,
            grid_half_extent_m: 15.0,
            grid_min_points: 2,
            ring_radii_m: vec![0.3, 0.6, 0.9],
            ring_count: 16,
            candidate_grid_step_m: 0.5,
            candidate_grid_margin_m: 1.5,
            standoff_m: 0.6,
            rollout_count: 5,
            direct_rollout_count: 2,
            leg_length_m: 3.0,
            leg_switch_m: 0.3,
            keep_out_margin_m: 0.4,
            route_obstacle_cost: 2.0,
            max_replans: 4,
            look_ahead_m: 0.5,
            route_max_off_area_m: 0.3,
            view_block_height_m: 1.0,
            rollout_cycle_s: 0.2,
            follower_period_s: 0.01,
            yaw_rate_gain: 3.0,
            max_yaw_rate_deg_s: 60.0,
            max_speed_mps: 1.0,
            max_accel_mps2: 1.5,
            dir_diff_thre_rad: 0.1,
            stop_dis_thre_m: 0.1,
            slow_dwn_dis_thre_m: 0.75,
            switch_time_thre_s: 1.0,
            rollout_stall_s: 5.0,
            rollout_stall_m: 0.3,
            rollout_follower_dynamics: false,
            rollout_turn_from_rest: true,
        }
    }
}

/// `[perception]`: the 2 Hz perception process (`perception::builder`). Defaults are the paper's
/// (Experimental Setup) where it gives a number.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PerceptionSection {
    /// Run the perception process at all (off: the graph grows only by `ground`).
    pub enabled: bool,
    /// Tick period, seconds of platform time (2 Hz).
    pub tick_s: f64,
    /// Detector score floor for admission (paper: 0.4).
    pub admission_score: f64,
    /// The floor `verify_present` lowers its class to.
    pub verify_score: f64,
    /// Same-image detections overlapping by more than this mask IoU are one object (paper: 0.8).
    pub mask_iou: f64,
    /// Fewest on-surface lidar returns for an observation (paper: 10).
    pub min_surface_returns: usize,
    /// The same for verify_present's re-check (with the accumulated scan).
    pub verify_min_returns: usize,
    /// Novel-viewpoint gate: frames from within this distance of the last processed pose are
    /// skipped, metres (paper: 0.3).
    pub novel_viewpoint_m: f64,
    /// Box erosion on each side when the detector gives no mask, as a fraction of the box.
    pub box_erode_fraction: f64,
    /// A range gap splitting a mask's points into surfaces, metres.
    pub surface_gap_m: f64,
    /// Camera visibility filter: pixel cell size, and the depth kept behind a cell's nearest return
    /// (m); the lidar, below the camera, sees past edges what the camera sees as the object.
    pub visible_cell_px: u32,
    pub visible_depth_m: f64,
    /// Depth edges: a surface whose returns all lie within this many pixels of the mask's border
    /// is the neighbour the mask borders, not the object (skipped when the mask is deeper); 0 keeps
    /// every surface. 2.
    pub edge_band_px: u32,
    /// Sweeps stamped within this window before the image lift its detections, seconds.
    pub sweep_window_s: f64,
    /// Farthest lifted point from the camera, metres.
    pub max_range_m: f64,
    /// A cluster larger than the class prior's maximum times this is refused as mask bleed.
    pub size_slack: f64,
    /// The graph's merge pass runs every this many processed frames.
    pub merge_every: u32,
    /// Processed frames `verify_present` re-checks.
    pub recent_frames: usize,
}

impl Default for PerceptionSection {
    fn default() -> Self {
        let p = crate::perception::builder::PerceptionParams::default();
        Self {
            enabled: true,
            tick_s: p.tick_s,
            admission_score: p.admission_score,
            verify_score: p.verify_score,
            mask_iou: p.mask_iou,
            min_surface_returns: p.min_surface_returns,
            verify_min_returns: p.verify_min_returns,
            novel_viewpoint_m: p.novel_viewpoint_m,
            box_erode_fraction: p.box_erode_fraction,
            surface_gap_m: p.surface_gap_m,
            visible_cell_px: p.visible_cell_px,
            visible_depth_m: p.visible_depth_m,
            edge_band_px: p.edge_band_px,
            sweep_window_s: p.sweep_window_s,
            max_range_m: p.max_range_m,
            size_slack: p.size_slack,
            merge_every: p.merge_every,
            recent_frames: p.recent_frames,
        }
    }
}

impl PerceptionSection {
    pub fn params(&self, lift: &LiftSection) -> crate::perception::builder::PerceptionParams {
        crate::perception::builder::PerceptionParams {
            tick_s: self.tick_s,
            admission_score: self.admission_score,
            verify_score: self.verify_score,
            mask_iou: self.mask_iou,
            min_surface_returns: self.min_surface_returns,
            verify_min_returns: self.verify_min_returns,
            novel_viewpoint_m: self.novel_viewpoint_m,
            box_erode_fraction: self.box_erode_fraction,
            surface_gap_m: self.surface_gap_m,
            visible_cell_px: self.visible_cell_px,
            visible_depth_m: self.visible_depth_m,
            edge_band_px: self.edge_band_px,
            sweep_window_s: self.sweep_window_s,
            max_range_m: self.max_range_m,
            floor_clearance_m: lift.params().floor_clearance_m,
            sensor_height_m: lift.params().sensor_height_m,
            size_slack: self.size_slack,
            merge_every: self.merge_every,
            recent_frames: self.recent_frames,
        }
    }
}

/// Why a configuration file was refused.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("{path}: {source}")]
    Read {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
}

impl Config {
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        })?;
        toml::from_str(&text).map_err(|e| ConfigError::Parse {
            path: path.display().to_string(),
            message: e.to_string(),
        })
    }

    /// The defaults as a commented TOML file, for `serve --help` and as a starting point.
    pub fn help_text() -> String {
        let body = toml::to_string(&Config::default()).unwrap_or_default();
        format!(
            "Configuration (--config FILE, TOML). Every field is optional; these are the defaults.\n\
             Thresholds follow the paper and the challenge platform; see src/config.rs for each field's meaning.\n\n{body}"
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml_and_unknown_fields_are_refused() {
        let text = toml::to_string(&Config::default()).expect("serialise");
        let back: Config = toml::from_str(&text).expect("parse");
        assert_eq!(back, Config::default());
        assert!(
            toml::from_str::<Config>("[drive]\narrival_tolerance_m = 1.0\n")
                .is_ok_and(|c| c.drive.arrival_tolerance_m == 1.0)
        );
        assert!(toml::from_str::<Config>("[drive]\narival_tolerance_m = 1.0\n").is_err());
        assert_eq!(
            Config::default().drive.arrival_tolerance_m,
            1.25,
            "the paper's tolerance"
        );
    }

    #[test]
    fn lift_section_maps_to_the_lift_params() {
        let p = LiftSection::default().params();
        assert!((p.elevation_floor_rad.to_degrees() + 15.0).abs() < 1e-9);
        let d = LiftParams::default();
        assert!((p.cone_half_angle_rad - d.cone_half_angle_rad).abs() < 1e-12);
        assert_eq!(
            (p.min_cone_returns, p.size_slack, p.depth_window_m),
            (d.min_cone_returns, d.size_slack, d.depth_window_m)
        );
    }

    #[test]
    fn detector_section_defaults_are_the_papers_and_map_to_the_detector_params() {
        let d = DetectorSection::default();
        // The score floor is the loop's `[perception] admission_score` (paper 0.4), passed per call.
        assert_eq!((d.nms_iou, d.intra_op_threads), (0.5, 2));
        assert_eq!(d.onnx_params(), None, "no model, no ONNX detector");
        let c: Config = toml::from_str(
            "[detector]\nmodel = \"m.onnx\"\nlayout = \"yolo_text\"\nintra_op_threads = 1\n",
        )
        .expect("parse");
        let p = c.detector.onnx_params().expect("a model is set");
        assert_eq!(p.model_path, PathBuf::from("m.onnx"));
        assert_eq!(p.expect_layout, Some(LayoutKind::YoloText));
        assert_eq!((p.intra_op_threads, p.nms_iou), (1, 0.5));
        assert!(toml::from_str::<Config>("[detector]\nlayout = \"yolo\"\n").is_err());
    }

    #[test]
    fn segmenter_section_needs_both_models_and_inherits_the_runtime() {
        let none = SegmenterSection::default();
        assert_eq!(
            none.sam_params(None),
            Ok(None),
            "no models, no segmentation stage"
        );
        let c: Config = toml::from_str(
            "[segmenter]\nencoder = \"e.onnx\"\ndecoder = \"d.onnx\"\nresize = \"stretch\"\n",
        )
        .expect("parse");
        let p = c
            .segmenter
            .sam_params(Some(Path::new("/lib/ort.so")))
            .expect("valid")
            .expect("a pair is set");
        assert_eq!(p.resize, SamResize::Stretch);
        assert_eq!((p.input_size_px, p.mask_threshold), (1024, 0.0));
        assert_eq!(p.ort_library, Some(PathBuf::from("/lib/ort.so")));
        let half: Config = toml::from_str("[segmenter]\nencoder = \"e.onnx\"\n").expect("parse");
        assert!(half.segmenter.sam_params(None).is_err(), "an encoder alone");
    }
}
