//! The live and recorded backends behind `contract::Platform`: ROS 2 over DDS (`ros2/`), MCAP
//! recording (`record`) and replay (`replay`), and what they share: CDR (`cdr`), decoding ROS
//! messages into sensor frames (`decode`, `frames`) and their settings (`params`).

pub mod cdr;
pub mod decode;
pub mod frames;
pub mod params;
pub mod record;
pub mod replay;
pub mod ros2;

pub use params::{RecordParams, RosParams};
