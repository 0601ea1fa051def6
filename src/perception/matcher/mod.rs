//! Label matchers: how well a phrase names a detector class ([`crate::contract::LabelMatcher`]).
//!
//! [`minilm::MiniLmMatcher`] embeds both phrases with all-MiniLM-L6-v2 (int8 ONNX, through `ort`
//! and the `tokenizers` crate) and compares them by cosine; [`lexical::LexicalMatcher`] reduces
//! them to head nouns with a synonym table, the fallback when the model file is absent.
//! [`matcher_from_env`] picks one: MiniLM when its files are there and the runtime loads, else
//! lexical, saying why in a warning.

pub mod lexical;
pub mod minilm;

use std::path::PathBuf;
use std::sync::Arc;

use crate::contract::SharedMatcher;

use self::lexical::{LexicalMatcher, LexicalParams};
use self::minilm::{MiniLmMatcher, MiniLmParams};

/// The environment variable naming the MiniLM ONNX file (`scripts/fetch_models.sh` sets it).
pub const MINILM_MODEL_ENV: &str = "EMBODIED_NAV_MINILM_MODEL";
/// The environment variable naming MiniLM's `tokenizer.json`.
pub const MINILM_TOKENIZER_ENV: &str = "EMBODIED_NAV_MINILM_TOKENIZER";

/// Where the text encoder is and how the matchers decide (`[matcher]` in the configuration).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MatcherSettings {
    /// The MiniLM ONNX file; `None`: `$EMBODIED_NAV_MINILM_MODEL`.
    pub model_path: Option<PathBuf>,
    /// Its `tokenizer.json`; `None`: `$EMBODIED_NAV_MINILM_TOKENIZER`.
    pub tokenizer_path: Option<PathBuf>,
    /// The ONNX Runtime library; `None`: `$EMBODIED_NAV_ORT_LIB`.
    pub ort_library: Option<PathBuf>,
    pub minilm: MiniLmParams,
    pub lexical: LexicalParams,
}

/// The matcher the server uses: MiniLM when the model and tokenizer files exist and ONNX Runtime
/// loads, else the lexical matcher, with a `tracing::warn!` saying why.
pub fn matcher_from_env(settings: &MatcherSettings) -> SharedMatcher {
    let from_env = |p: &Option<PathBuf>, var: &str| {
        p.clone()
            .or_else(|| std::env::var_os(var).map(PathBuf::from))
    };
    let model = from_env(&settings.model_path, MINILM_MODEL_ENV);
    let tokenizer = from_env(&settings.tokenizer_path, MINILM_TOKENIZER_ENV);
    let why = match (&model, &tokenizer) {
        (None, _) => format!("no MiniLM model named ([matcher] model_path or {MINILM_MODEL_ENV})"),
        (_, None) => format!(
            "no MiniLM tokenizer named ([matcher] tokenizer_path or {MINILM_TOKENIZER_ENV})"
        ),
        (Some(m), Some(t)) => {
            match MiniLmMatcher::load(m, t, settings.ort_library.as_deref(), settings.minilm) {
                Ok(matcher) => {
                    tracing::info!(model = %m.display(), "label matcher: MiniLM");
                    return Arc::new(matcher);
                }
                Err(e) => e.to_string(),
            }
        }
    };
    tracing::warn!(
        reason = %why,
        "label matcher: falling back to the lexical matcher (head nouns and synonyms); \
         run scripts/fetch_models.sh for the MiniLM text encoder"
    );
    Arc::new(LexicalMatcher::with_params(settings.lexical))
}
