//! The lexical label matcher: the fallback when the MiniLM text encoder is absent.
//!
//! A phrase is reduced to a *head* (the object class it names) and its *modifiers*:
//! lower case, words only; cut before the first preposition or relative word ("the plant **in** a
//! pot" -> "the plant"); articles, determiners, colour and size adjectives dropped (never the last
//! word: "orange" stays a fruit); the last word made singular; then the longest ending that the
//! synonym table knows (`data/synonyms.json`, compiled in) is replaced by its group's canonical
//! name; the last word is the head, the rest its modifiers ("wooden bedside table" -> head
//! `nightstand`, modifiers `[wooden]`; "desk chair" -> `chair`, `[office]`).
//!
//! Similarity ([`LexicalParams`]): 1 for the same head and modifiers (synonyms included, and
//! compounds written apart: "book shelf" = "bookshelf"); [`LexicalParams::head_match`] (0.9) when
//! the heads agree and one phrase's modifiers include the other's ("wooden chair" ~ "chair");
//! [`LexicalParams::related`] (0.6) when the heads agree but the modifiers conflict ("coffee table"
//! / "dining table") or one head is a compound ending in the other ("armchair" / "chair"): close
//! kin, under the threshold, which the palette detector draws its confusions from; else 0.
//!
//! ```
//! use embodied_nav_mcp::contract::LabelMatcher;
//! use embodied_nav_mcp::perception::matcher::lexical::LexicalMatcher;
//! let m = LexicalMatcher::builtin();
//! assert!(m.same("the couches", "sofa"));
//! assert!(m.same("wooden chair", "chair"));
//! assert!(!m.same("armchair", "chair"));
//! ```

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use serde::Deserialize;

use crate::contract::LabelMatcher;

/// The synonym table shipped with the server.
pub const BUILTIN_SYNONYMS_JSON: &str = include_str!("../../../data/synonyms.json");

/// Words that end the noun phrase naming the object: what follows locates or qualifies it.
const CUT_WORDS: &[&str] = &[
    "of",
    "with",
    "on",
    "in",
    "near",
    "by",
    "at",
    "under",
    "beside",
    "besides",
    "next",
    "behind",
    "from",
    "for",
    "to",
    "against",
    "above",
    "below",
    "between",
    "inside",
    "outside",
    "over",
    "beneath",
    "underneath",
    "onto",
    "into",
    "across",
    "along",
    "around",
    "opposite",
    "that",
    "which",
    "who",
    "where",
    "closest",
    "nearest",
    "farthest",
    "furthest",
];

/// Articles, determiners, quantifiers: carry no class.
const DETERMINERS: &[&str] = &[
    "the", "a", "an", "this", "that", "these", "those", "some", "any", "my", "your", "our",
    "their", "his", "her", "its", "each", "every", "all", "both", "another", "other", "one", "two",
    "three", "four", "five", "several", "many", "few",
];

/// Colour and size adjectives: they pick an instance, not a class.
const ADJECTIVES: &[&str] = &[
    "red",
    "green",
    "blue",
    "yellow",
    "orange",
    "purple",
    "pink",
    "brown",
    "black",
    "white",
    "grey",
    "gray",
    "beige",
    "cream",
    "golden",
    "gold",
    "silver",
    "navy",
    "teal",
    "turquoise",
    "maroon",
    "violet",
    "tan",
    "dark",
    "pale",
    "bright",
    "colored",
    "coloured",
    "small",
    "large",
    "big",
    "little",
    "tiny",
    "huge",
    "giant",
    "tall",
    "short",
    "long",
    "wide",
    "narrow",
    "medium",
    "sized",
    "low",
    "high",
];

/// Plurals that rules do not undo.
const IRREGULAR_PLURALS: &[(&str, &str)] = &[
    ("people", "person"),
    ("men", "man"),
    ("women", "woman"),
    ("children", "child"),
    ("mice", "mouse"),
    ("feet", "foot"),
    ("teeth", "tooth"),
    ("knives", "knife"),
    ("shelves", "shelf"),
    ("leaves", "leaf"),
    ("halves", "half"),
    ("shoes", "shoe"),
    ("stairs", "stairs"),
    ("glasses", "glass"),
    ("scissors", "scissors"),
    ("blinds", "blind"),
];

/// The similarity levels and the threshold.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LexicalParams {
    /// Same head, one phrase's modifiers contained in the other's ("wooden chair" ~ "chair").
    /// 0.9: the value issue #5 specifies; above the threshold, below an identical name.
    pub head_match: f64,
    /// Kin but not the same class: same head with conflicting modifiers, or a compound head
    /// ending in the other ("armchair" / "chair"). 0.6: under the threshold, at the floor the
    /// palette detector's confusions draw from (`confusion_min_similarity`), and where MiniLM puts
    /// related but distinct classes (`../shared/models/README.md`: unrelated below about 0.6).
    pub related: f64,
    /// Same class at and above this. 0.85: admits a head match, refuses kin.
    pub threshold: f64,
}

impl Default for LexicalParams {
    fn default() -> Self {
        Self {
            head_match: 0.9,
            related: 0.6,
            threshold: 0.85,
        }
    }
}

/// A phrase reduced to what names its class.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NormalisedPhrase {
    /// The last word after synonyms are made canonical ("nightstand" for "bedside table").
    pub head: String,
    /// The words before the head, in order.
    pub modifiers: Vec<String>,
    /// The kept words joined without spaces, to match compounds written apart.
    pub joined: String,
}

#[derive(Deserialize)]
struct SynonymFile {
    groups: Vec<Vec<String>>,
}

/// Why a synonym table was refused.
#[derive(Debug, thiserror::Error)]
pub enum SynonymError {
    #[error("synonym table: {0}")]
    Parse(#[from] serde_json::Error),
    #[error("synonym table: an empty group at index {0}")]
    EmptyGroup(usize),
}

/// The lexical matcher (see the module doc). Normalised phrases are cached: the perception loop
/// asks about the same labels every frame.
pub struct LexicalMatcher {
    params: LexicalParams,
    /// Lower-case phrase -> its group's canonical name.
    synonyms: HashMap<String, String>,
    /// The longest synonym entry, in words.
    max_entry_words: usize,
    cache: Mutex<HashMap<String, Arc<Option<NormalisedPhrase>>>>,
}

impl std::fmt::Debug for LexicalMatcher {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LexicalMatcher")
            .field("params", &self.params)
            .field("synonyms", &self.synonyms.len())
            .finish()
    }
}

impl LexicalMatcher {
    /// A matcher over a synonym table in the `data/synonyms.json` format.
    pub fn from_json(text: &str, params: LexicalParams) -> Result<Self, SynonymError> {
        let file: SynonymFile = serde_json::from_str(text)?;
        let mut synonyms = HashMap::new();
        let mut max_entry_words = 1;
        for (i, group) in file.groups.iter().enumerate() {
            let Some(canonical) = group.first() else {
                return Err(SynonymError::EmptyGroup(i));
            };
            let canonical = words(canonical).join(" ");
            for entry in group {
                let w = words(entry);
                max_entry_words = max_entry_words.max(w.len());
                synonyms.insert(w.join(" "), canonical.clone());
            }
        }
        Ok(Self {
            params,
            synonyms,
            max_entry_words,
            cache: Mutex::new(HashMap::new()),
        })
    }

    /// The built-in table with the default levels. The table is compiled in and a test parses
    /// it, so it cannot fail at run time; were it broken, the matcher would run without synonyms.
    pub fn builtin() -> Self {
        Self::with_params(LexicalParams::default())
    }

    /// The built-in table with these levels.
    pub fn with_params(params: LexicalParams) -> Self {
        Self::from_json(BUILTIN_SYNONYMS_JSON, params).unwrap_or_else(|e| {
            tracing::warn!(error = %e, "built-in synonym table unreadable; matching without it");
            Self {
                params,
                synonyms: HashMap::new(),
                max_entry_words: 1,
                cache: Mutex::new(HashMap::new()),
            }
        })
    }

    pub fn params(&self) -> &LexicalParams {
        &self.params
    }

    /// The phrase reduced to head and modifiers; `None` when no word is left ("the", "").
    pub fn normalise(&self, phrase: &str) -> Option<NormalisedPhrase> {
        let mut kept: Vec<String> = Vec::new();
        for w in words(phrase) {
            if CUT_WORDS.contains(&w.as_str()) && !kept.is_empty() {
                break;
            }
            if DETERMINERS.contains(&w.as_str()) || CUT_WORDS.contains(&w.as_str()) {
                continue;
            }
            kept.push(w);
        }
        // Adjectives go only when a noun follows them.
        let last = kept.len().checked_sub(1)?;
        let mut kept: Vec<String> = kept
            .into_iter()
            .enumerate()
            .filter(|(i, w)| *i == last || !ADJECTIVES.contains(&w.as_str()))
            .map(|(_, w)| w)
            .collect();
        if let Some(head) = kept.last_mut() {
            *head = singular(head);
        }
        let joined = kept.concat();
        // The longest ending the synonym table knows is replaced by its canonical name.
        for n in (1..=self.max_entry_words.min(kept.len())).rev() {
            let ending = kept[kept.len() - n..].join(" ");
            if let Some(canonical) = self.synonyms.get(&ending) {
                kept.truncate(kept.len() - n);
                kept.extend(canonical.split(' ').map(str::to_string));
                break;
            }
        }
        // A head word that is itself a one-word synonym takes its canonical name too
        // ("mini fridge" -> mini refrigerator).
        if let Some(head) = kept.last_mut()
            && let Some(canonical) = self.synonyms.get(head.as_str())
            && !canonical.contains(' ')
        {
            *head = canonical.clone();
        }
        let head = kept.pop()?;
        Some(NormalisedPhrase {
            head,
            modifiers: kept,
            joined,
        })
    }

    fn cached(&self, phrase: &str) -> Arc<Option<NormalisedPhrase>> {
        let mut cache = self.cache.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(n) = cache.get(phrase) {
            return n.clone();
        }
        let n = Arc::new(self.normalise(phrase));
        cache.insert(phrase.to_string(), n.clone());
        n
    }

    /// Similarity of two normalised phrases (see the module doc).
    pub fn similarity_of(&self, a: &NormalisedPhrase, b: &NormalisedPhrase) -> f64 {
        if (a.head == b.head && a.modifiers == b.modifiers) || a.joined == b.joined {
            return 1.0;
        }
        // A compound written apart on one side only ("book shelf" vs "bookshelf" head).
        if a.joined == b.head && b.modifiers.is_empty()
            || b.joined == a.head && a.modifiers.is_empty()
        {
            return 1.0;
        }
        if a.head == b.head {
            let within = |x: &[String], y: &[String]| x.iter().all(|m| y.contains(m));
            if within(&a.modifiers, &b.modifiers) || within(&b.modifiers, &a.modifiers) {
                return self.params.head_match;
            }
            return self.params.related;
        }
        let compound_of = |long: &str, short: &str| {
            short.len() >= 3 && long.len() > short.len() && long.ends_with(short)
        };
        if compound_of(&a.head, &b.head) || compound_of(&b.head, &a.head) {
            return self.params.related;
        }
        0.0
    }
}

impl LabelMatcher for LexicalMatcher {
    fn name(&self) -> &str {
        "lexical"
    }

    fn similarity(&self, a: &str, b: &str) -> f64 {
        let (na, nb) = (self.cached(a), self.cached(b));
        match (na.as_ref(), nb.as_ref()) {
            (Some(x), Some(y)) => self.similarity_of(x, y),
            _ => 0.0,
        }
    }

    fn threshold(&self) -> f64 {
        self.params.threshold
    }
}

/// Lower-case words: letters and digits; anything else separates ("TV-cabinet" -> tv, cabinet).
fn words(phrase: &str) -> Vec<String> {
    phrase
        .to_lowercase()
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .map(str::to_string)
        .collect()
}

/// The singular of an English noun, by the rules that cover indoor object names.
pub fn singular(word: &str) -> String {
    if let Some((_, s)) = IRREGULAR_PLURALS.iter().find(|(p, _)| *p == word) {
        return (*s).to_string();
    }
    let n = word.len();
    if n <= 3 {
        return word.to_string();
    }
    if let Some(stem) = word.strip_suffix("ies") {
        return format!("{stem}y");
    }
    for ending in ["sses", "xes", "ches", "shes", "zzes"] {
        if word.ends_with(ending) {
            return word[..n - 2].to_string();
        }
    }
    if word.ends_with('s') && !["ss", "us", "is"].iter().any(|e| word.ends_with(e)) {
        return word[..n - 1].to_string();
    }
    word.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn m() -> LexicalMatcher {
        LexicalMatcher::builtin()
    }

    /// One case: the similarity of two phrases.
    fn check(a: &str, b: &str, expected: f64) {
        let m = m();
        let s = m.similarity(a, b);
        assert!(
            (s - expected).abs() < 1e-12,
            "{a:?} vs {b:?}: {s}, expected {expected}"
        );
        assert!(
            (m.similarity(b, a) - s).abs() < 1e-12,
            "{a:?} vs {b:?}: not symmetric"
        );
    }

    #[test]
    fn the_builtin_table_parses_with_forty_groups_and_no_entry_twice() {
        let file: SynonymFile = serde_json::from_str(BUILTIN_SYNONYMS_JSON).expect("parses");
        assert!(file.groups.len() >= 40, "{} groups", file.groups.len());
        let mut seen = std::collections::HashSet::new();
        for g in &file.groups {
            for e in g {
                assert!(seen.insert(e.clone()), "{e:?} in two groups");
                assert_eq!(e, &e.to_lowercase(), "{e:?} not lower case");
            }
        }
    }

    #[test]
    fn synonyms_and_identical_names_score_one() {
        check("sofa", "couch", 1.0);
        check("tv", "television", 1.0);
        check("fridge", "refrigerator", 1.0);
        check("nightstand", "bedside table", 1.0);
        check("wooden bedside table", "wooden nightstand", 1.0);
        check("The Chairs", "chair", 1.0);
        check("book shelf", "bookshelf", 1.0);
        check("TV-cabinet", "tv stand", 1.0);
        check("trash can", "garbage bin", 1.0);
    }

    #[test]
    fn articles_colours_sizes_and_locations_are_dropped() {
        check("the red chair", "chair", 1.0);
        check("a small white lamp", "lamp", 1.0);
        check("the plant in a pot", "plant", 1.0);
        check("the cup of coffee on the table", "cup", 1.0);
        check("the chair closest to the door", "chair", 1.0);
        // The last word is never an adjective to drop: orange the fruit.
        check("orange", "orange", 1.0);
        check("orange", "fruit", 0.0);
    }

    #[test]
    fn head_noun_match_scores_point_nine_and_kin_point_six() {
        check("wooden chair", "chair", 0.9);
        check("office chair", "chair", 0.9);
        check("the plant in a pot", "potted plant", 0.9);
        check("tv remote", "remote", 1.0); // a synonym of the remote group
        check("coffee table", "dining table", 0.6);
        check("armchair", "chair", 0.6);
        check("chair", "table", 0.0);
        check("", "chair", 0.0);
        check("the", "the", 0.0);
    }

    #[test]
    fn plurals_become_singular() {
        for (p, s) in [
            ("chairs", "chair"),
            ("shelves", "shelf"),
            ("boxes", "box"),
            ("benches", "bench"),
            ("dishes", "dish"),
            ("glasses", "glass"),
            ("batteries", "battery"),
            ("shoes", "shoe"),
            ("sofas", "sofa"),
            ("glass", "glass"),
            ("bus", "bus"),
            ("mice", "mouse"),
        ] {
            assert_eq!(singular(p), s, "{p}");
        }
        check("three pillows", "pillow", 1.0);
        check("the potted plants", "potted plant", 1.0);
    }

    #[test]
    fn threshold_admits_head_matches_and_refuses_kin() {
        let m = m();
        assert!(m.same("wooden chair", "chair"));
        assert!(!m.same("armchair", "chair"));
        assert!(!m.same("coffee table", "dining table"));
        let classes: Vec<String> = ["table", "chair", "armchair", "sofa"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        assert_eq!(m.best_match("the couch", &classes), Some((3, 1.0)));
        assert_eq!(m.best_match("an office chair", &classes), Some((1, 0.9)));
        assert_eq!(m.best_match("lamp", &classes), None);
    }

    #[test]
    fn every_fixture_label_matches_itself_and_most_find_a_prior_class() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let prior: Vec<String> = crate::perception::vocab::prior_classes();
        let m = m();
        let mut labels = std::collections::BTreeSet::new();
        for entry in std::fs::read_dir(dir.join("fixtures/scenes")).expect("scenes") {
            let path = entry.expect("entry").path();
            if path.extension().is_some_and(|e| e == "json") {
                let v: serde_json::Value =
                    serde_json::from_str(&std::fs::read_to_string(&path).expect("read"))
                        .expect("json");
                for o in v["objects"].as_array().into_iter().flatten() {
                    if let Some(l) = o["label"].as_str() {
                        labels.insert(l.to_string());
                    }
                }
            }
        }
        assert!(labels.len() > 50, "{} labels", labels.len());
        let mut matched = 0;
        for l in &labels {
            assert_eq!(m.similarity(l, l), 1.0, "{l}");
            if m.best_match(l, &prior).is_some() {
                matched += 1;
            }
        }
        // The prior covers the common classes; a few fixture labels (globe, stapler) are outside
        // it on purpose, for expand_vocab.
        assert!(
            matched * 10 >= labels.len() * 7,
            "{matched} of {} fixture labels match a prior class",
            labels.len()
        );
    }
}
