//! What the server believes about the world, built only from what the platform sends: the
//! accumulated registered scan ([`scan_map`]) and, in later parts, pose history, terrain and the
//! object graph. Everything here is pure (values in, values out; ARCHITECTURE invariant 5).

pub mod comparative;
pub mod graph;
pub mod scan_map;
pub mod state;
pub mod traversable;

pub use scan_map::{ConeQuery, ConeReturns, ScanMap, ScanMapParams};
