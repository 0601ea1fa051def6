//! The `Grounder` seam: a phrase and one encoded panorama face in, the VLM's 2D boxes out
//! (`contract::vlm::VlmBox`, in the face's pixels, with the model's optional `distance_m`).
//!
//! `ground` calls a [`Grounder`] once per face and lifts each box with the lidar
//! (`perception::lift`); the VLM proposes, geometry measures. Implementations: the HTTP client
//! (`perception::vlm_client::VlmClient`, OpenAI-compatible chat completions or Anthropic
//! messages), which in simulation talks to the sim's VLM over loopback.
//!
//! The trait is object-safe (`Box<dyn Grounder>`, `Arc<dyn Grounder>`): [`Grounder::ground`]
//! returns a boxed `Send` future, so the MCP layer can hold any grounder and await it on tokio.
//!
//! Every failure is a [`GroundError`] with a stable snake_case [`GroundError::code`] and a
//! [`GroundError::hint`] the MCP client's model can act on (invariant 3: refusals are results).

use std::future::Future;
use std::pin::Pin;

use crate::contract::vlm::{VlmBox, VlmFormatError};

use super::faces::{EncodedFace, FaceFormat};

/// The future a [`Grounder`] returns.
pub type GroundFuture<'a> =
    Pin<Box<dyn Future<Output = Result<Vec<VlmBox>, GroundError>> + Send + 'a>>;

/// Asks a vision-language model where `phrase` is in one face.
pub trait Grounder: Send + Sync {
    /// Boxes of `phrase` in `face`, in the face's pixels, strictly validated against its size.
    /// `async fn ground(&self, phrase, face) -> Result<Vec<VlmBox>, GroundError>`, boxed.
    fn ground<'a>(&'a self, phrase: &'a str, face: &'a EncodedFace) -> GroundFuture<'a>;

    /// The encoding this grounder wants its faces in (callers encode with it).
    fn face_format(&self) -> FaceFormat {
        FaceFormat::Png
    }
}

/// Why grounding failed. `attempts` counts HTTP requests made (1 + retries).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GroundError {
    #[error("the VLM did not answer within {timeout_ms} ms ({attempts} attempts)")]
    Timeout { timeout_ms: u64, attempts: u32 },
    #[error("the VLM answered HTTP {status} ({attempts} attempts): {body_excerpt}")]
    Http {
        status: u16,
        body_excerpt: String,
        attempts: u32,
    },
    #[error(
        "the VLM's answer is not the JSON box format: {detail}; answer began: {answer_excerpt}"
    )]
    Malformed {
        detail: String,
        answer_excerpt: String,
    },
    #[error("the VLM's box {index} {bbox:?} lies outside the {width}x{height} face or is inverted")]
    BoxOutOfImage {
        index: usize,
        bbox: [f64; 4],
        width: u32,
        height: u32,
    },
    #[error("no VLM server answers at {url} ({attempts} attempts): {detail}")]
    Unreachable {
        url: String,
        detail: String,
        attempts: u32,
    },
    #[error("the VLM refused the {media_type} image (HTTP {status}): {body_excerpt}")]
    RefusedImage {
        status: u16,
        media_type: String,
        body_excerpt: String,
    },
    #[error("the VLM server's reply is not a {dialect} response: {detail}")]
    BadResponse { dialect: String, detail: String },
    #[error("the connection to the VLM broke ({attempts} attempts): {detail}")]
    Transport { detail: String, attempts: u32 },
}

impl GroundError {
    /// Stable snake_case code of the refusal (part of the MCP result contract; never rename).
    pub fn code(&self) -> &'static str {
        match self {
            GroundError::Timeout { .. } => "vlm_timeout",
            GroundError::Http { .. } => "vlm_http_error",
            GroundError::Malformed { .. } => "vlm_malformed",
            GroundError::BoxOutOfImage { .. } => "vlm_box_out_of_image",
            GroundError::Unreachable { .. } => "vlm_unreachable",
            GroundError::RefusedImage { .. } => "vlm_refused_image",
            GroundError::BadResponse { .. } => "vlm_bad_response",
            GroundError::Transport { .. } => "vlm_transport_error",
        }
    }

    /// What the MCP client's model can do about it.
    pub fn hint(&self) -> &'static str {
        match self {
            GroundError::Timeout { .. } => {
                "The VLM is slow or overloaded. Call ground again in a moment; if it keeps timing \
                 out, the operator should raise the VLM timeout or use a faster model."
            }
            GroundError::Http { status: 429, .. } => {
                "The VLM is rate-limiting this server. Wait before calling ground again; meanwhile \
                 use tools over handles you already have."
            }
            GroundError::Http {
                status: 401 | 403, ..
            } => {
                "The VLM rejected this server's credentials; retrying will not help. The operator \
                 must put a valid API key in the environment variable the VLM config names."
            }
            GroundError::Http { status: 404, .. } => {
                "The VLM endpoint or model was not found; retrying will not help. The operator \
                 must fix the VLM base_url or model name."
            }
            GroundError::Http { status, .. } if *status >= 500 => {
                "The VLM server failed. Call ground again later; meanwhile use tools over handles \
                 you already have."
            }
            GroundError::Http { .. } => {
                "The VLM rejected the request; the same request will fail again. Try ground with a \
                 different, plainer phrase, or report the error to the operator."
            }
            GroundError::Malformed { .. } => {
                "The VLM did not answer in the JSON box format. Call ground again with a short \
                 concrete noun phrase (for example 'blue chair')."
            }
            GroundError::BoxOutOfImage { .. } => {
                "The VLM answered with a box outside the image, so its boxes for this view cannot \
                 be trusted. Call ground again, or with a plainer phrase."
            }
            GroundError::Unreachable { .. } => {
                "No VLM server is reachable, so grounding is unavailable until the operator starts \
                 it. Use tools that need no new grounding (handles you already have, explore)."
            }
            GroundError::RefusedImage { .. } => {
                "The VLM cannot read the image format this server sends; retrying will not help. \
                 The operator must change the VLM image_format or use a vision-capable model."
            }
            GroundError::BadResponse { .. } => {
                "The VLM server does not speak the configured dialect; retrying will not help. The \
                 operator must check the VLM dialect and base_url."
            }
            GroundError::Transport { .. } => {
                "The connection to the VLM broke mid-request. Call ground again."
            }
        }
    }

    /// The error for an answer `contract::vlm::parse_answer` rejected. A confidence outside 0..1
    /// breaks the box format, so it is `vlm_malformed`.
    pub fn from_format(error: VlmFormatError, answer: &str) -> GroundError {
        match error {
            VlmFormatError::OutOfImage {
                index,
                bbox,
                width,
                height,
            } => GroundError::BoxOutOfImage {
                index,
                bbox,
                width,
                height,
            },
            other @ (VlmFormatError::Malformed(_) | VlmFormatError::BadConfidence { .. }) => {
                GroundError::Malformed {
                    detail: other.to_string(),
                    answer_excerpt: excerpt(answer, EXCERPT_CHARS),
                }
            }
        }
    }
}

/// Longest excerpt of a body or answer kept in an error (chars).
pub const EXCERPT_CHARS: usize = 240;

/// The first `max_chars` characters of `text`, with an ellipsis when cut.
pub fn excerpt(text: &str, max_chars: usize) -> String {
    let t = text.trim();
    match t.char_indices().nth(max_chars) {
        Some((cut, _)) => format!("{}...", &t[..cut]),
        None => t.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all() -> Vec<GroundError> {
        vec![
            GroundError::Timeout {
                timeout_ms: 1,
                attempts: 1,
            },
            GroundError::Http {
                status: 500,
                body_excerpt: String::new(),
                attempts: 1,
            },
            GroundError::Malformed {
                detail: String::new(),
                answer_excerpt: String::new(),
            },
            GroundError::BoxOutOfImage {
                index: 0,
                bbox: [0.0; 4],
                width: 1,
                height: 1,
            },
            GroundError::Unreachable {
                url: String::new(),
                detail: String::new(),
                attempts: 1,
            },
            GroundError::RefusedImage {
                status: 400,
                media_type: "image/png".into(),
                body_excerpt: String::new(),
            },
            GroundError::BadResponse {
                dialect: "openai".into(),
                detail: String::new(),
            },
            GroundError::Transport {
                detail: String::new(),
                attempts: 1,
            },
        ]
    }

    #[test]
    fn codes_are_distinct_snake_case_and_every_error_has_a_hint() {
        let errors = all();
        let mut codes: Vec<&str> = errors.iter().map(GroundError::code).collect();
        for c in &codes {
            assert!(c.starts_with("vlm_"), "{c}");
            assert!(
                c.chars().all(|ch| ch.is_ascii_lowercase() || ch == '_'),
                "{c}"
            );
        }
        codes.sort();
        codes.dedup();
        assert_eq!(codes.len(), errors.len());
        assert!(errors.iter().all(|e| e.hint().len() > 20));
    }

    #[test]
    fn http_hints_follow_the_status() {
        let http = |status| GroundError::Http {
            status,
            body_excerpt: String::new(),
            attempts: 1,
        };
        assert!(http(429).hint().contains("rate-limiting"));
        assert!(http(401).hint().contains("API key"));
        assert!(http(503).hint().contains("failed"));
        assert!(http(422).hint().contains("same request will fail again"));
    }

    #[test]
    fn format_errors_map_to_their_codes() {
        let out = VlmFormatError::OutOfImage {
            index: 2,
            bbox: [0.0, 0.0, 700.0, 10.0],
            width: 640,
            height: 640,
        };
        assert_eq!(
            GroundError::from_format(out, "").code(),
            "vlm_box_out_of_image"
        );
        let conf = VlmFormatError::BadConfidence {
            index: 0,
            confidence: 3.0,
        };
        assert_eq!(GroundError::from_format(conf, "").code(), "vlm_malformed");
        let bad = GroundError::from_format(VlmFormatError::Malformed("x".into()), &"é".repeat(500));
        let GroundError::Malformed { answer_excerpt, .. } = bad else {
            panic!("not malformed: {bad:?}");
        };
        assert_eq!(answer_excerpt.chars().count(), EXCERPT_CHARS + 3);
    }
}
