//! Tool arguments: phrases and handles only (ARCHITECTURE invariant 1). No input schema contains a
//! number; every object denies unknown fields; phrases have a maximum length; handles match
//! `^(obj|psg)_[0-9]+$`. Arguments are deserialized inside the handler, so a bad argument is an
//! `isError` result the model can correct, never a JSON-RPC error.

use std::borrow::Cow;

use schemars::{JsonSchema, Schema, SchemaGenerator, json_schema};
use serde::Deserialize;

use crate::handle::{HANDLE_PATTERN, MAX_HANDLE_LEN};

use super::refusal::Refusal;

/// Longest phrase accepted, in characters.
pub const MAX_PHRASE_CHARS: usize = 200;
/// Most handles one argument list may carry.
pub const MAX_HANDLES: usize = 64;

/// Text naming objects or a place ("the blue chair", "a potted plant").
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(transparent)]
pub struct Phrase(pub String);

impl JsonSchema for Phrase {
    fn schema_name() -> Cow<'static, str> {
        "Phrase".into()
    }
    fn inline_schema() -> bool {
        true
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "string",
            "minLength": 1,
            "maxLength": MAX_PHRASE_CHARS,
            "description": "A phrase naming what to look for, in plain words: a class with optional colour or size (\"the blue chair\", \"a small lamp\"). Never coordinates."
        })
    }
}

impl Phrase {
    /// The phrase, trimmed, or the refusal that names what is wrong with it.
    pub fn validated(&self) -> Result<&str, Refusal> {
        let p = self.0.trim();
        if p.is_empty() {
            return Err(Refusal::new(
                "empty_phrase",
                "the phrase is empty",
                "Pass the object's name, e.g. \"chair\" or \"the red mug\".",
            ));
        }
        if p.chars().count() > MAX_PHRASE_CHARS {
            return Err(Refusal::new(
                "phrase_too_long",
                format!(
                    "the phrase has {} characters; at most {MAX_PHRASE_CHARS} are accepted",
                    p.chars().count()
                ),
                "Name one object class with at most a colour or size word; put relations (near, between) into separate calls.",
            ));
        }
        if p.chars().any(char::is_control) {
            return Err(Refusal::new(
                "control_character",
                "the phrase contains a control character",
                "Send plain text without newlines or control characters.",
            ));
        }
        Ok(p)
    }
}

/// A handle minted by this server (`obj_7`, `psg_2`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(transparent)]
pub struct HandleText(pub String);

impl JsonSchema for HandleText {
    fn schema_name() -> Cow<'static, str> {
        "Handle".into()
    }
    fn inline_schema() -> bool {
        true
    }
    fn json_schema(_: &mut SchemaGenerator) -> Schema {
        json_schema!({
            "type": "string",
            "pattern": HANDLE_PATTERN,
            "maxLength": MAX_HANDLE_LEN,
            "description": "A handle returned by this server's tools (obj_N for an object, psg_N for a passage)."
        })
    }
}

/// `ground`, `expand_vocab`, `verify_present`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PhraseArgs {
    pub phrase: Phrase,
}

/// `nearest`, `farthest`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ComparativeArgs {
    /// The objects to choose among (handles from `ground`).
    #[schemars(length(min = 1, max = 64))]
    pub candidates: Vec<HandleText>,
    /// The object distances are measured to; never itself the answer.
    pub anchor: HandleText,
}

/// `between`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct BetweenArgs {
    pub a: HandleText,
    pub b: HandleText,
}

/// `drive_to`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DriveToArgs {
    /// Where to go: an object (drive near it) or a passage (drive through its midpoint).
    pub handle: HandleText,
    /// Keep-outs: a passage handle avoids that corridor, an object handle the zone near it.
    #[serde(default)]
    #[schemars(length(max = 64))]
    pub avoid: Vec<HandleText>,
}

/// `explore`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ExploreArgs {
    /// Keep-outs, as for `drive_to`.
    #[serde(default)]
    #[schemars(length(max = 64))]
    pub avoid: Vec<HandleText>,
}

/// `orbit`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct OrbitArgs {
    pub handle: HandleText,
}

/// What `publish` sends.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, JsonSchema, Default)]
#[serde(rename_all = "snake_case")]
pub enum PublishMode {
    /// One object handle: its box as the object-reference answer (`/selected_object_marker`).
    #[default]
    Object,
    /// The number of distinct objects among the handles (`/numerical_response`).
    Count,
}

/// `publish`.
#[derive(Debug, Clone, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PublishArgs {
    /// The answer: one object handle (mode object), or every handle to count (mode count).
    #[schemars(length(min = 1, max = 64))]
    pub handles: Vec<HandleText>,
    #[serde(default)]
    pub mode: PublishMode,
}

/// Deserialize a tool's arguments, turning every serde complaint into a refusal.
pub fn parse<T: for<'de> Deserialize<'de>>(
    tool: &str,
    args: Option<&serde_json::Map<String, serde_json::Value>>,
    usage: &str,
) -> Result<T, Refusal> {
    let value = serde_json::Value::Object(args.cloned().unwrap_or_default());
    serde_json::from_value(value).map_err(|e| {
        let msg = e.to_string();
        let hint = if msg.contains("invalid type") && (msg.contains("integer") || msg.contains("floating point")) {
            format!("Numbers are never accepted: pass handles (strings like \"obj_3\" returned by ground) or phrases. Usage: {usage}")
        } else {
            format!("Usage: {usage}")
        };
        Refusal::new("invalid_arguments", format!("{tool}: {msg}"), hint)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(v: serde_json::Value) -> serde_json::Map<String, serde_json::Value> {
        v.as_object().cloned().unwrap_or_default()
    }

    #[test]
    fn bad_arguments_become_refusals() {
        let r = parse::<DriveToArgs>(
            "drive_to",
            Some(&obj(serde_json::json!({"handle": 3}))),
            "{handle}",
        );
        assert!(
            r.as_ref()
                .is_err_and(|r| r.code == "invalid_arguments" && r.hint.contains("Numbers")),
            "{r:?}"
        );
        let r = parse::<DriveToArgs>(
            "drive_to",
            Some(&obj(serde_json::json!({"handle": "obj_1", "x": 2}))),
            "{handle}",
        );
        assert!(r.is_err_and(|r| r.message.contains("unknown field")));
        let r = parse::<PhraseArgs>("ground", None, "{phrase}");
        assert!(r.is_err_and(|r| r.message.contains("missing field")));
        let ok = parse::<PublishArgs>(
            "publish",
            Some(&obj(serde_json::json!({"handles": ["obj_1"]}))),
            "",
        );
        assert!(ok.is_ok_and(|a| a.mode == PublishMode::Object));
    }

    #[test]
    fn phrases_are_checked() {
        assert_eq!(Phrase(" chair ".into()).validated().ok(), Some("chair"));
        assert_eq!(
            Phrase("  ".into()).validated().err().map(|r| r.code),
            Some("empty_phrase")
        );
        assert_eq!(
            Phrase("a\u{7}b".into()).validated().err().map(|r| r.code),
            Some("control_character")
        );
        assert_eq!(
            Phrase("x".repeat(201)).validated().err().map(|r| r.code),
            Some("phrase_too_long")
        );
    }
}
