//! The VLM box wire format, defined once: the grounding prompt the server's client sends and the
//! JSON answer it parses strictly. The simulator's VLM speaks exactly this.
//!
//! The answer is a JSON object `{"boxes": [...]}`; each box is
//! `{"label": str, "bbox_2d": [x_min, y_min, x_max, y_max], "confidence": 0..1, "distance_m": m?}`
//! with `bbox_2d` in pixels of the image that was sent (x right, y down). `distance_m` is the model's
//! own estimate of the range, kept only for the `no_lift` ablation arm.

use serde::{Deserialize, Serialize};

/// The marker that starts the phrase line of a grounding prompt.
pub const PHRASE_MARKER: &str = "Phrase: ";

/// One detection in the wire format.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VlmBox {
    pub label: String,
    pub bbox_2d: [f64; 4],
    pub confidence: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distance_m: Option<f64>,
}

/// The whole answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct VlmAnswer {
    pub boxes: Vec<VlmBox>,
}

/// Why an answer was rejected.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VlmFormatError {
    #[error("the answer is not the JSON box format: {0}")]
    Malformed(String),
    #[error("box {index} lies outside the {width}x{height} image or is inverted: {bbox:?}")]
    OutOfImage {
        index: usize,
        bbox: [f64; 4],
        width: u32,
        height: u32,
    },
    #[error("box {index} has confidence {confidence} outside 0..1")]
    BadConfidence { index: usize, confidence: f64 },
}

/// The prompt that asks for boxes of `phrase`. One line carries the phrase after [`PHRASE_MARKER`].
pub fn grounding_prompt(phrase: &str, width: u32, height: u32) -> String {
    format!(
        "You are given one {width}x{height} perspective view from a robot's camera. Find every object that \
         matches the phrase below. Answer with JSON only, no prose: \
         {{\"boxes\": [{{\"label\": <the object's class>, \"bbox_2d\": [x_min, y_min, x_max, y_max] in pixels \
         of this image, \"confidence\": <0..1>, \"distance_m\": <your estimate of its distance in metres>}}]}}. \
         Answer {{\"boxes\": []}} when nothing matches.\n{PHRASE_MARKER}{phrase}"
    )
}

/// The phrase of a prompt made by [`grounding_prompt`].
pub fn phrase_of_prompt(prompt: &str) -> Option<&str> {
    prompt
        .lines()
        .rev()
        .find_map(|l| l.strip_prefix(PHRASE_MARKER))
        .map(str::trim)
        .filter(|p| !p.is_empty())
}

/// Parse an answer strictly. Models often wrap JSON in a Markdown fence; that one wrapping is
/// accepted, nothing else.
pub fn parse_answer(text: &str, width: u32, height: u32) -> Result<VlmAnswer, VlmFormatError> {
    let t = text.trim();
    let t = t
        .strip_prefix("```json")
        .or_else(|| t.strip_prefix("```"))
        .and_then(|s| s.strip_suffix("```"))
        .unwrap_or(t)
        .trim();
    let answer: VlmAnswer =
        serde_json::from_str(t).map_err(|e| VlmFormatError::Malformed(e.to_string()))?;
    for (index, b) in answer.boxes.iter().enumerate() {
        let [x0, y0, x1, y1] = b.bbox_2d;
        let (w, h) = (width as f64, height as f64);
        let finite = b.bbox_2d.iter().all(|v| v.is_finite());
        if !finite || x0 < 0.0 || y0 < 0.0 || x1 > w || y1 > h || x1 <= x0 || y1 <= y0 {
            return Err(VlmFormatError::OutOfImage {
                index,
                bbox: b.bbox_2d,
                width,
                height,
            });
        }
        if !(0.0..=1.0).contains(&b.confidence) {
            return Err(VlmFormatError::BadConfidence {
                index,
                confidence: b.confidence,
            });
        }
    }
    Ok(answer)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prompt_carries_the_phrase() {
        let p = grounding_prompt("the blue chair", 640, 640);
        assert_eq!(phrase_of_prompt(&p), Some("the blue chair"));
    }

    #[test]
    fn strict_parsing() {
        let ok = r#"```json
{"boxes": [{"label": "chair", "bbox_2d": [1, 2, 30, 40], "confidence": 0.9}]}
```"#;
        assert_eq!(parse_answer(ok, 64, 64).map(|a| a.boxes.len()), Ok(1));
        assert!(matches!(
            parse_answer(
                "{\"boxes\": [{\"label\": \"x\", \"bbox_2d\": [0,0,70,10], \"confidence\": 1}]}",
                64,
                64
            ),
            Err(VlmFormatError::OutOfImage { .. })
        ));
        assert!(matches!(
            parse_answer("I see a chair", 64, 64),
            Err(VlmFormatError::Malformed(_))
        ));
        assert!(matches!(
            parse_answer("{\"boxes\": [], \"extra\": 1}", 64, 64),
            Err(VlmFormatError::Malformed(_))
        ));
    }
}
