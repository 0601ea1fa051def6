//! Class names of closed-vocabulary ONNX models: the COCO table NanoDet-m reports, the `names`
//! custom metadata ultralytics writes into its exports, and a sidecar file next to the model.
//!
//! Labels are reported with spaces ("potted plant", "traffic light"), the form the model's phrases
//! and the label matcher use; [`same_class`] treats `_` and ` ` alike and ignores case, so a
//! vocabulary written either way selects the same classes.

use std::path::{Path, PathBuf};

/// COCO's 80 classes in the order of NanoDet-m's class tensor (`../shared/models/README.md`).
pub const COCO_CLASSES: [&str; 80] = [
    "person",
    "bicycle",
    "car",
    "motorcycle",
    "airplane",
    "bus",
    "train",
    "truck",
    "boat",
    "traffic light",
    "fire hydrant",
    "stop sign",
    "parking meter",
    "bench",
    "bird",
    "cat",
    "dog",
    "horse",
    "sheep",
    "cow",
    "elephant",
    "bear",
    "zebra",
    "giraffe",
    "backpack",
    "umbrella",
    "handbag",
    "tie",
    "suitcase",
    "frisbee",
    "skis",
    "snowboard",
    "sports ball",
    "kite",
    "baseball bat",
    "baseball glove",
    "skateboard",
    "surfboard",
    "tennis racket",
    "bottle",
    "wine glass",
    "cup",
    "fork",
    "knife",
    "spoon",
    "bowl",
    "banana",
    "apple",
    "sandwich",
    "orange",
    "broccoli",
    "carrot",
    "hot dog",
    "pizza",
    "donut",
    "cake",
    "chair",
    "couch",
    "potted plant",
    "bed",
    "dining table",
    "toilet",
    "tv",
    "laptop",
    "mouse",
    "remote",
    "keyboard",
    "cell phone",
    "microwave",
    "oven",
    "toaster",
    "sink",
    "refrigerator",
    "book",
    "clock",
    "vase",
    "scissors",
    "teddy bear",
    "hair drier",
    "toothbrush",
];

/// A class name as reported: underscores to spaces, trimmed.
pub fn display_name(raw: &str) -> String {
    raw.trim().replace('_', " ")
}

/// Whether two class names name the same class (case, `_` versus ` `, outer space ignored).
pub fn same_class(a: &str, b: &str) -> bool {
    let norm = |s: &str| s.trim().replace('_', " ").to_lowercase();
    norm(a) == norm(b)
}

/// Parse a class list: a JSON array of names, a JSON object `{"0": "person", ...}`, or the Python
/// dict literal ultralytics writes into its `names` metadata (`{0: 'person', 1: 'bicycle'}`).
/// Indices must run 0..K without gaps.
pub fn parse_names(text: &str) -> Result<Vec<String>, String> {
    let text = text.trim();
    if let Ok(value) = serde_json::from_str::<serde_json::Value>(text) {
        return match value {
            serde_json::Value::Array(items) => items
                .iter()
                .map(|v| {
                    v.as_str()
                        .map(display_name)
                        .ok_or_else(|| format!("class name {v} is not a string"))
                })
                .collect(),
            serde_json::Value::Object(map) => {
                let mut pairs = Vec::with_capacity(map.len());
                for (k, v) in map {
                    let index: usize = k
                        .trim()
                        .parse()
                        .map_err(|_| format!("class index {k:?} is not a number"))?;
                    let name = v
                        .as_str()
                        .ok_or_else(|| format!("class name {v} is not a string"))?;
                    pairs.push((index, name.to_string()));
                }
                indexed(pairs)
            }
            other => Err(format!(
                "expected a list or a map of class names, got {other}"
            )),
        };
    }
    parse_python_dict(text).and_then(indexed)
}

fn indexed(mut pairs: Vec<(usize, String)>) -> Result<Vec<String>, String> {
    pairs.sort_by_key(|(i, _)| *i);
    for (want, (got, _)) in pairs.iter().enumerate() {
        if *got != want {
            return Err(format!(
                "class indices must run 0..K; index {want} is missing"
            ));
        }
    }
    Ok(pairs.into_iter().map(|(_, n)| display_name(&n)).collect())
}

/// `{0: 'person', 1: "it's"}`: integer keys, single- or double-quoted values with backslash escapes.
fn parse_python_dict(text: &str) -> Result<Vec<(usize, String)>, String> {
    let body = text
        .strip_prefix('{')
        .and_then(|t| t.strip_suffix('}'))
        .ok_or_else(|| format!("not a list, a map or a Python dict of names: {text:.60}"))?;
    let mut chars = body.chars().peekable();
    let mut pairs = Vec::new();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace() || *c == ',') {
            chars.next();
        }
        if chars.peek().is_none() {
            break;
        }
        let mut key = String::new();
        while let Some(c) = chars.next_if(|c| *c != ':') {
            key.push(c);
        }
        if chars.next() != Some(':') {
            return Err(format!("expected ':' after {key:?}"));
        }
        let index: usize = key
            .trim()
            .parse()
            .map_err(|_| format!("class index {:?} is not a number", key.trim()))?;
        while chars.next_if(|c| c.is_whitespace()).is_some() {}
        let quote = match chars.next() {
            Some(q @ ('\'' | '"')) => q,
            other => {
                return Err(format!(
                    "expected a quoted name for class {index}, got {other:?}"
                ));
            }
        };
        let mut name = String::new();
        loop {
            match chars.next() {
                Some('\\') => match chars.next() {
                    Some(c) => name.push(c),
                    None => return Err(format!("unterminated name for class {index}")),
                },
                Some(c) if c == quote => break,
                Some(c) => name.push(c),
                None => return Err(format!("unterminated name for class {index}")),
            }
        }
        pairs.push((index, name));
    }
    Ok(pairs)
}

/// The sidecar files looked for next to `model`: `<stem>.names.json`, then `<stem>.names.txt` (one
/// name a line).
pub fn sidecar_paths(model: &Path) -> [PathBuf; 2] {
    [
        model.with_extension("names.json"),
        model.with_extension("names.txt"),
    ]
}

/// Class names from a sidecar next to the model, if one exists.
pub fn sidecar_names(model: &Path) -> Result<Option<(PathBuf, Vec<String>)>, String> {
    for path in sidecar_paths(model) {
        if !path.is_file() {
            continue;
        }
        let text =
            std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
        let names = if path.extension().is_some_and(|e| e == "txt") {
            text.lines()
                .map(str::trim)
                .filter(|l| !l.is_empty())
                .map(display_name)
                .collect()
        } else {
            parse_names(&text).map_err(|e| format!("{}: {e}", path.display()))?
        };
        return Ok(Some((path, names)));
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ultralytics_names_metadata_parses() {
        let names = parse_names("{0: 'person', 1: 'traffic light', 2: \"it's\", 3: 'a\\'b'}");
        assert_eq!(
            names.as_deref(),
            Ok(&["person", "traffic light", "it's", "a'b"].map(String::from)[..])
        );
    }

    #[test]
    fn json_lists_and_maps_parse_and_gaps_are_refused() {
        assert_eq!(
            parse_names(r#"["cup", "potted_plant"]"#),
            Ok(vec!["cup".to_string(), "potted plant".to_string()])
        );
        assert_eq!(
            parse_names(r#"{"1": "b", "0": "a"}"#),
            Ok(vec!["a".to_string(), "b".to_string()])
        );
        assert!(parse_names("{0: 'a', 2: 'c'}").is_err_and(|e| e.contains("index 1")));
        assert!(parse_names("person, bicycle").is_err());
    }

    #[test]
    fn class_names_compare_across_underscores_and_case() {
        assert!(same_class("Potted_Plant", "potted plant"));
        assert!(!same_class("plant", "potted plant"));
        assert_eq!(COCO_CLASSES[16], "dog");
        assert_eq!(COCO_CLASSES[58], "potted plant");
    }
}
