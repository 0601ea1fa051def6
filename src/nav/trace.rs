//! `serve --trace FILE`: one JSON object per line, in the order things happened: sensor-frame
//! stamps, tool calls and their results, and every Pose2D, Marker and count sent. Only platform time
//! appears (no wall clock), so a scripted session on the simulator traces identically every run.

use std::io::Write;

use serde_json::{Value, json};

/// A trace sink.
pub struct Trace {
    out: Box<dyn Write + Send>,
    failed: bool,
}

impl Trace {
    pub fn new(out: Box<dyn Write + Send>) -> Self {
        Self { out, failed: false }
    }

    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        Ok(Self::new(Box::new(std::io::BufWriter::new(
            std::fs::File::create(path)?,
        ))))
    }

    /// Write one event. A failing sink is reported once and then ignored: tracing never stops a run.
    pub fn event(&mut self, kind: &str, stamp_ns: u64, body: Value) {
        if self.failed {
            return;
        }
        let line = json!({ "kind": kind, "stamp_ns": stamp_ns, "body": body });
        let ok = writeln!(self.out, "{line}").and_then(|_| self.out.flush());
        if let Err(e) = ok {
            tracing::warn!(error = %e, "trace file write failed; tracing stops");
            self.failed = true;
        }
    }
}
