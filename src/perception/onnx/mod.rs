//! ONNX models through `ort` (load-dynamic): the runtime loader shared by the detector and the
//! text encoder of the label matcher, and [`detector::OnnxDetector`], the `contract::Detector` for
//! NanoDet-m and YOLO-World exports. [`layout`] recognises a model from its inputs and outputs,
//! [`preprocess`] makes its input tensor, [`decode`] turns its outputs into boxes (with NMS), and
//! [`classes`] holds the COCO table and reads the class names an export carries. All pure except
//! [`runtime`] and [`detector`].

pub mod classes;
pub mod decode;
pub mod detector;
pub mod layout;
pub mod preprocess;
pub mod runtime;
pub mod sam;

pub use detector::{
    ClassEmbedder, NanodetBench, OnnxDetector, OnnxDetectorParams, TableEmbedder, bench_nanodet,
};
pub use sam::{SamParams, SamResize, SamSegmenter};
