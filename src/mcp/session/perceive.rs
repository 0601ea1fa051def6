//! The perception process inside the session: ticks as platform time passes (`sync`), and the two
//! tools over it, `expand_vocab` and `verify_present`.

use super::*;

use crate::perception::builder::Perception;
use crate::perception::vocab::{Placement, class_phrases};

impl Session {
    /// Run the perception process's tick if one is due at the platform's time: capture the newest
    /// image and process it. In simulation the render happens now, so ticks are in lockstep with
    /// platform time; a live platform hands its latest frame (a stale one is skipped and counted).
    pub(crate) fn perceive_if_due(&mut self) {
        let now = self.platform.now_ns();
        let Some(p) = self.perception.as_mut() else {
            return;
        };
        if !p.take_tick(now) {
            return;
        }
        if let Some(frame) = self.platform.capture_image() {
            self.world.ingest(frame);
        }
        let fp = self.face_params();
        let cam_z = self.config.lift.camera_offset_z_m;
        let Some(p) = self.perception.as_mut() else {
            return;
        };
        let before = p.stats;
        let report = p.tick(&mut self.world, &fp, cam_z, &self.priors);
        let after = p.stats;
        if after.processed > before.processed {
            let observed: Vec<String> = report
                .observed
                .iter()
                .map(|(h, _, _)| h.to_string())
                .collect();
            self.trace(
                "perception",
                json!({
                    "observed": observed,
                    "minted": after.minted - before.minted,
                    "merged": after.merged - before.merged,
                    "records": self.world.graph.len(),
                }),
            );
        }
    }

    fn perception_off() -> Refusal {
        Refusal::new(
            "perception_off",
            "this server runs without a background detector",
            "Use ground with the phrase: it asks the vision model directly.",
        )
    }

    /// Remember a phrase the model named this question (explore stops on a new record of its class).
    pub(crate) fn note_phrase(&mut self, phrase: &str) {
        for part in class_phrases(phrase) {
            if !self.question_phrases.contains(&part) {
                self.question_phrases.push(part);
            }
        }
    }

    /// `expand_vocab(phrase)`.
    pub fn expand_vocab(&mut self, phrase: &str) -> Result<VocabResult, Refusal> {
        self.sync();
        self.note_phrase(phrase);
        let matcher = self.matcher.clone();
        let Some(p) = self.perception.as_mut() else {
            return Err(Self::perception_off());
        };
        let placed = p.expand(phrase, matcher.as_ref()).map_err(|e| {
            Refusal::new(
                e.code(),
                e.to_string(),
                "Use ground with the phrase: it asks the vision model directly.",
            )
        })?;
        let mut r = VocabResult {
            phrase: phrase.to_string(),
            added: Vec::new(),
            already_present: Vec::new(),
            unavailable: Vec::new(),
            vocabulary_size: p.vocabulary().classes().len(),
            detector: p.detector_name().to_string(),
        };
        for pl in placed {
            match pl {
                Placement::Added { class } => r.added.push(class),
                Placement::Present { class, similarity } => r.already_present.push(PresentClass {
                    class,
                    similarity: round(similarity, 1000.0),
                }),
                Placement::Refused { phrase } => r.unavailable.push(phrase),
            }
        }
        if r.added.is_empty() && r.already_present.is_empty() {
            return Err(Refusal::new(
                "vocab_fixed",
                format!(
                    "the detector's vocabulary was fixed when its model was exported and has no class close to \"{phrase}\""
                ),
                "Use ground with the phrase: the vision model is not limited to the detector's classes.",
            ));
        }
        self.trace(
            "expand_vocab",
            json!({ "phrase": phrase, "added": r.added }),
        );
        Ok(r)
    }

    /// `verify_present(phrase)`: lower the class's admission threshold, re-check recent frames.
    pub fn verify_present(&mut self, phrase: &str) -> Result<VerifyResult, Refusal> {
        self.sync();
        self.note_phrase(phrase);
        let matcher = self.matcher.clone();
        if self.perception.is_none() {
            return Err(Self::perception_off());
        }
        // The class: the vocabulary's match for the phrase, added first when it is new.
        let placed = self.expand_vocab(phrase)?;
        let class = placed
            .added
            .first()
            .cloned()
            .or_else(|| placed.already_present.first().map(|p| p.class.clone()))
            .unwrap_or_else(|| phrase.to_string());
        let fp = self.face_params();
        let cam_z = self.config.lift.camera_offset_z_m;
        let Some(p) = self.perception.as_mut() else {
            return Err(Self::perception_off());
        };
        let (report, frames_checked) = p.verify(&class, &mut self.world, &fp, cam_z, &self.priors);
        let threshold = p.vocabulary().admission(&class, p.params.admission_score);
        let mut observed: Vec<Handle> = Vec::new();
        let mut best: Option<(Handle, f64)> = None;
        for (h, _, score) in &report.observed {
            let h = self.world.graph.get(*h).map(|r| r.handle).unwrap_or(*h);
            if !observed.contains(&h) {
                observed.push(h);
            }
            if best.is_none_or(|(_, s)| *score > s) {
                best = Some((h, *score));
            }
        }
        let pose = self.world.pose().map(|(_, p)| p.xy());
        let held = || {
            self.world
                .graph
                .records()
                .filter(|r| matcher.same(&r.label, &class) || r.label == class)
                .map(|r| {
                    let d = match (r.bbox, pose) {
                        (Some(b), Some(p)) => b.distance_xy(p),
                        _ => f64::INFINITY,
                    };
                    (r.handle, d)
                })
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(h, _)| h)
        };
        let chosen = best.map(|(h, _)| h).or_else(held);
        let rec = chosen.and_then(|h| self.world.graph.get(h)).cloned();
        let note = match (&rec, best) {
            (Some(_), Some(_)) => format!(
                "Found in the re-check of {frames_checked} recent frames at the lowered threshold {threshold}."
            ),
            (Some(_), None) => "Not in the recent frames, but a record of this class was seen earlier; drive_to it to look again.".to_string(),
            (None, _) => format!(
                "Not found in {frames_checked} recent frames even at threshold {threshold}; the class stays lowered, so it is recorded if it comes into view. Explore, or answer that it is not present."
            ),
        };
        let result = VerifyResult {
            phrase: phrase.to_string(),
            class,
            found: rec.is_some(),
            handle: rec.as_ref().map(|r| r.handle.to_string()),
            label: rec.as_ref().map(|r| r.label.clone()),
            confidence: rec.as_ref().map(|r| round(r.confidence, 1000.0)),
            measured: rec.as_ref().is_some_and(|r| r.measured()),
            bbox: rec.as_ref().and_then(|r| r.bbox.as_ref().map(BoxOut::from)),
            observed: observed.iter().map(|h| h.to_string()).collect(),
            threshold,
            frames_checked,
            note,
        };
        Ok(result)
    }

    /// Install the perception process (the wiring: a detector per platform) and the label matcher.
    pub fn with_perception(
        mut self,
        perception: Option<Perception>,
        matcher: SharedMatcher,
    ) -> Self {
        self.world.graph.set_matcher(matcher.clone());
        self.matcher = matcher;
        self.perception = perception;
        self.sync();
        self
    }
}
