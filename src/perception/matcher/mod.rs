//! Label matchers: how well a phrase names a detector class ([`crate::contract::LabelMatcher`]).
//!
//! [`minilm::MiniLmMatcher`] embeds both phrases with all-MiniLM-L6-v2 (int8 ONNX, through `ort`
//! and the `tokenizers` crate) and compares them by cosine; [`lexical::LexicalMatcher`] reduces
//! them to head nouns with a synonym table, the fallback when the model file is absent.
//! [`choose_matcher`] picks one: MiniLM when its files are named and the runtime loads, else
//! lexical, saying why (and the command that fetches the files) in a warning. Which files: the
//! configuration's lookup (`crate::config`); nothing here reads the environment.

pub mod lexical;
pub mod minilm;

use std::path::PathBuf;
use std::sync::Arc;

use crate::contract::SharedMatcher;

use self::lexical::{LexicalMatcher, LexicalParams};
use self::minilm::{MiniLmMatcher, MiniLmParams};

/// Where the text encoder is and how the matchers decide: what `crate::config` builds from
/// `[matcher]` (paths already looked up: the configured file, else the variable, else the model
/// cache folder).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MatcherSettings {
    /// The MiniLM ONNX file; `None`: none, the lexical matcher.
    pub model_path: Option<PathBuf>,
    /// Its `tokenizer.json`; `None`: none, the lexical matcher.
    pub tokenizer_path: Option<PathBuf>,
    /// The ONNX Runtime library; `None`: the one this process already loaded.
    pub ort_library: Option<PathBuf>,
    pub minilm: MiniLmParams,
    pub lexical: LexicalParams,
}

/// What the fallback warning tells a user to run for the MiniLM files.
pub const FETCH_MODELS_HINT: &str = "run scripts/fetch_models.sh from a clone of the repository \
     (it fills the model cache folder; no export needed)";

/// The matcher the server uses: MiniLM when the model and tokenizer are named and ONNX Runtime
/// loads, else the lexical matcher, with a `tracing::warn!` saying why and what to run.
pub fn choose_matcher(settings: &MatcherSettings) -> SharedMatcher {
    let why = match (&settings.model_path, &settings.tokenizer_path) {
        (None, _) => "no MiniLM model found ([matcher] model_path, EMBODIED_NAV_MINILM_MODEL, \
                      or the model cache folder)"
            .to_string(),
        (_, None) => "no MiniLM tokenizer found ([matcher] tokenizer_path, \
                      EMBODIED_NAV_MINILM_TOKENIZER, or the model cache folder)"
            .to_string(),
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
         for the MiniLM text encoder, {FETCH_MODELS_HINT}"
    );
    Arc::new(LexicalMatcher::with_params(settings.lexical))
}
