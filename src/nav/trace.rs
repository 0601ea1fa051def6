//! `serve --trace FILE`: one JSON object per line, in the order things happened: sensor-frame
//! stamps, tool calls and their results, and every Pose2D, Marker and count sent. Only platform time
//! appears (no wall clock), so a scripted session on the simulator traces identically every run.
//!
//! A trace can also feed a tap (`serve --record`: the same events on the recording's JSON channel),
//! with or without a file.

use std::io::Write;

use serde_json::{Value, json};

/// Where trace events go besides the file: `(kind, stamp_ns, event)`, the event as the file has it.
pub type TraceTap = Box<dyn FnMut(&str, u64, &Value) + Send>;

/// A trace sink.
pub struct Trace {
    out: Option<Box<dyn Write + Send>>,
    failed: bool,
    tap: Option<TraceTap>,
}

impl Trace {
    pub fn new(out: Box<dyn Write + Send>) -> Self {
        Self {
            out: Some(out),
            failed: false,
            tap: None,
        }
    }

    /// A trace with no file, only a tap.
    pub fn tap_only(tap: TraceTap) -> Self {
        Self {
            out: None,
            failed: false,
            tap: Some(tap),
        }
    }

    pub fn create(path: &std::path::Path) -> std::io::Result<Self> {
        Ok(Self::new(Box::new(std::io::BufWriter::new(
            std::fs::File::create(path)?,
        ))))
    }

    /// Send every event to `tap` as well.
    pub fn with_tap(mut self, tap: TraceTap) -> Self {
        self.tap = Some(tap);
        self
    }

    /// Write one event. A failing sink is reported once and then ignored: tracing never stops a run.
    pub fn event(&mut self, kind: &str, stamp_ns: u64, body: Value) {
        let line = json!({ "kind": kind, "stamp_ns": stamp_ns, "body": body });
        if let Some(tap) = self.tap.as_mut() {
            tap(kind, stamp_ns, &line);
        }
        if self.failed {
            return;
        }
        let Some(out) = self.out.as_mut() else {
            return;
        };
        let ok = writeln!(out, "{line}").and_then(|_| out.flush());
        if let Err(e) = ok {
            tracing::warn!(error = %e, "trace file write failed; tracing stops");
            self.failed = true;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::{Arc, Mutex};

    #[test]
    fn the_tap_sees_every_event_the_file_gets() {
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = seen.clone();
        let file = Arc::new(Mutex::new(Vec::<u8>::new()));
        struct Shared(Arc<Mutex<Vec<u8>>>);
        impl Write for Shared {
            fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
                self.0
                    .lock()
                    .map_err(|_| std::io::Error::other("poisoned"))?
                    .extend_from_slice(b);
                Ok(b.len())
            }
            fn flush(&mut self) -> std::io::Result<()> {
                Ok(())
            }
        }
        let mut t =
            Trace::new(Box::new(Shared(file.clone()))).with_tap(Box::new(move |k, ns, v| {
                s.lock()
                    .expect("test lock")
                    .push((k.to_string(), ns, v.clone()));
            }));
        t.event("tool_call", 5, json!({ "name": "ground" }));
        let seen = seen.lock().expect("test lock");
        assert_eq!(seen.len(), 1);
        assert_eq!(seen[0].0, "tool_call");
        assert_eq!(seen[0].1, 5);
        let line = String::from_utf8(file.lock().expect("test lock").clone()).expect("utf8");
        let parsed: Value = serde_json::from_str(line.trim()).expect("one JSON line");
        assert_eq!(parsed, seen[0].2, "the same event");
        let mut only = Trace::tap_only(Box::new(|_, _, _| {}));
        only.event("x", 1, json!({}));
    }
}
