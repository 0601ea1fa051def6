//! ONNX models through `ort` (load-dynamic): the runtime loader shared by the detector and the
//! text encoder of the label matcher.

pub mod runtime;
