//! Reading a grounding phrase the way a VLM reads it: the head noun with its compound modifiers,
//! colour words and size words. Spatial relations ("near the window", "between the sofa and the
//! TV") are cut off and **not** resolved here: they are the server's job (geometry decides metrics).
//!
//! Matching rule for multi-word labels (decided here, used by [`LabelName::matches`]):
//! - the heads must be equal after plural folding and synonyms ("chairs" = "chair", "couch" = "sofa",
//!   "trash can" = "bin", "potted plant" = "plant");
//! - a label's own modifiers never block a match: "the table" matches "coffee table" and "dining
//!   table" (a coffee table is a table, and a model asked for a table boxes it);
//! - a phrase's modifier blocks a label that lacks it only when the scene uses that word as a label
//!   modifier: in a scene with "coffee table" and "dining table", "the coffee table" matches only the
//!   first; words the scene's labels never use ("wooden", "round", "left") are ignored.
//!
//! ```
//! use embodied_nav_mcp::sim::vlm::phrase::{parse_phrase, SizeWord};
//! let q = parse_phrase("the big blue chairs next to the window").unwrap();
//! assert_eq!(q.name.head, "chair");
//! assert_eq!(q.colours, vec!["blue"]);
//! assert_eq!(q.size, Some(SizeWord::Big));
//! ```

use crate::sim::colours::canonical_colour_word;

/// Words that open a relation clause; the noun phrase ends before the first of them.
pub const RELATION_WORDS: &[&str] = &[
    "on",
    "under",
    "near",
    "next",
    "closest",
    "nearest",
    "farthest",
    "furthest",
    "between",
    "in",
    "inside",
    "by",
    "with",
    "beside",
    "besides",
    "behind",
    "above",
    "below",
    "beneath",
    "at",
    "of",
    "to",
    "from",
    "against",
    "facing",
    "across",
    "along",
    "around",
    "opposite",
    "that",
    "which",
    "who",
    "where",
    "and",
    "or",
    "not",
    "without",
    "over",
    "underneath",
    "toward",
    "towards",
    "close",
    "far",
    "nearby",
    "is",
    "are",
    "placed",
    "located",
    "sitting",
    "standing",
];

/// Leading words that are not part of the noun phrase: articles, determiners, counts, the odd verb.
const DETERMINERS: &[&str] = &[
    "the", "a", "an", "this", "that", "these", "those", "some", "any", "every", "each", "all",
    "one", "two", "three", "four", "five", "find", "locate", "show", "me", "please", "where", "is",
    "are", "there", "my", "its", "other", "another",
];

/// Multi-word synonyms, folded to one canonical token before the head is taken.
const PHRASE_SYNONYMS: &[(&[&str], &str)] = &[
    (&["trash", "can"], "bin"),
    (&["garbage", "can"], "bin"),
    (&["waste", "bin"], "bin"),
    (&["trash", "bin"], "bin"),
    (&["recycling", "bin"], "bin"),
    (&["potted", "plant"], "plant"),
    (&["house", "plant"], "plant"),
    (&["night", "stand"], "nightstand"),
    (&["bedside", "table"], "nightstand"),
    (&["book", "shelf"], "bookshelf"),
    (&["book", "case"], "bookshelf"),
    (&["arm", "chair"], "armchair"),
    (&["tv", "monitor"], "tv"),
    (&["flat", "screen"], "tv"),
];

/// Single-word synonyms: (variant, canonical).
const WORD_SYNONYMS: &[(&str, &str)] = &[
    ("couch", "sofa"),
    ("settee", "sofa"),
    ("television", "tv"),
    ("telly", "tv"),
    ("refrigerator", "fridge"),
    ("trashcan", "bin"),
    ("wastebasket", "bin"),
    ("dustbin", "bin"),
    ("bookcase", "bookshelf"),
    ("nightstand", "nightstand"),
    ("cupboard", "cabinet"),
    ("painting", "picture"),
    ("artwork", "picture"),
    ("poster", "picture"),
    ("carpet", "rug"),
    ("drape", "curtain"),
    ("tub", "bathtub"),
    ("countertop", "counter"),
    ("pc", "computer"),
];

/// Irregular plurals (and words ending in "s" that are singular).
const IRREGULAR: &[(&str, &str)] = &[
    ("shelves", "shelf"),
    ("knives", "knife"),
    ("leaves", "leaf"),
    ("people", "person"),
    ("men", "man"),
    ("women", "woman"),
    ("feet", "foot"),
    ("mice", "mouse"),
    ("glasses", "glass"),
    ("series", "series"),
    ("species", "species"),
    ("couches", "couch"),
    ("blinds", "blind"),
];

/// A size word of the phrase, resolved among the visible objects of the named class.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SizeWord {
    /// big, large, huge, giant (and their comparatives): the largest by volume.
    Big,
    /// small, little, tiny, mini: the smallest by volume.
    Small,
    /// tall, high: the greatest height.
    Tall,
    /// short, low: the least height.
    Short,
}

impl SizeWord {
    fn of_word(w: &str) -> Option<SizeWord> {
        Some(match w {
            "big" | "bigger" | "biggest" | "large" | "larger" | "largest" | "huge" | "giant"
            | "massive" => SizeWord::Big,
            "small" | "smaller" | "smallest" | "little" | "tiny" | "mini" => SizeWord::Small,
            "tall" | "taller" | "tallest" | "high" | "higher" | "highest" => SizeWord::Tall,
            "short" | "shorter" | "shortest" | "low" | "lower" | "lowest" => SizeWord::Short,
            _ => return None,
        })
    }
}

/// A class name in canonical form: singular, synonyms folded, head last.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct LabelName {
    /// The head noun ("table" of "coffee table").
    pub head: String,
    /// The words before the head ("coffee").
    pub modifiers: Vec<String>,
}

impl LabelName {
    /// The canonical name of a scene label ("Potted Plants" -> head "plant").
    pub fn of_label(label: &str) -> Option<LabelName> {
        let words = canonical_words(&tokens(label));
        let (head, modifiers) = words.split_last()?;
        Some(LabelName {
            head: head.clone(),
            modifiers: modifiers.to_vec(),
        })
    }

    /// Whether a scene label (`self`) answers the phrase's name `query`, under the module's rule;
    /// `label_modifiers` is every modifier word some label of the scene uses.
    pub fn matches(&self, query: &LabelName, label_modifiers: &[String]) -> bool {
        self.head == query.head
            && query
                .modifiers
                .iter()
                .filter(|m| label_modifiers.contains(m))
                .all(|m| self.modifiers.contains(m))
    }
}

/// What the phrase asks for.
#[derive(Debug, Clone, PartialEq)]
pub struct Query {
    /// The class named, canonical.
    pub name: LabelName,
    /// The phrase's noun, as a model would label its box ("chair", "coffee table").
    pub display: String,
    /// Canonical colour words ("blue"); any of them matches.
    pub colours: Vec<&'static str>,
    /// A size word, if any.
    pub size: Option<SizeWord>,
}

/// Parse a phrase; `None` when it names nothing.
pub fn parse_phrase(phrase: &str) -> Option<Query> {
    let words = tokens(phrase);
    let start = words
        .iter()
        .position(|w| !DETERMINERS.contains(&w.as_str()))?;
    let rest = &words[start..];
    let end = rest
        .iter()
        .position(|w| RELATION_WORDS.contains(&w.as_str()))
        .unwrap_or(rest.len());
    let np = &rest[..end];
    let (last, before) = np.split_last()?;
    let mut colours = Vec::new();
    let mut size = None;
    let mut nouns = Vec::new();
    // The last word is the head even when it is a colour or size word ("the orange").
    for w in before {
        if let Some(c) = canonical_colour_word(w) {
            if !colours.contains(&c) {
                colours.push(c);
            }
        } else if let Some(s) = SizeWord::of_word(w) {
            size = size.or(Some(s));
        } else {
            nouns.push(w.clone());
        }
    }
    nouns.push(last.clone());
    let display = nouns.join(" ");
    let canonical = canonical_words(&nouns);
    let (head, modifiers) = canonical.split_last()?;
    Some(Query {
        name: LabelName {
            head: head.clone(),
            modifiers: modifiers.to_vec(),
        },
        display,
        colours,
        size,
    })
}

/// Lower-case words, punctuation, underscores and hyphens as separators.
fn tokens(text: &str) -> Vec<String> {
    text.to_lowercase()
        .split(|c: char| !c.is_alphanumeric() && c != '\'')
        .map(|w| w.trim_matches('\'').trim_end_matches("'s"))
        .filter(|w| !w.is_empty())
        .map(str::to_owned)
        .collect()
}

/// Singularise each word, then fold multi-word and single-word synonyms.
fn canonical_words(words: &[String]) -> Vec<String> {
    let singular: Vec<String> = words.iter().map(|w| singular(w)).collect();
    let mut out: Vec<String> = Vec::with_capacity(singular.len());
    let mut i = 0;
    while i < singular.len() {
        let folded = PHRASE_SYNONYMS.iter().find(|(seq, _)| {
            singular[i..].len() >= seq.len()
                && seq
                    .iter()
                    .zip(&singular[i..])
                    .all(|(a, b)| *a == b.as_str())
        });
        if let Some((seq, canon)) = folded {
            out.push((*canon).to_owned());
            i += seq.len();
        } else {
            let w = singular[i].as_str();
            let canon = WORD_SYNONYMS
                .iter()
                .find(|(v, _)| *v == w)
                .map_or(w, |(_, c)| *c);
            out.push(canon.to_owned());
            i += 1;
        }
    }
    out
}

/// English plural folding good enough for furniture: "boxes", "shelves", "benches", "chairs".
pub fn singular(word: &str) -> String {
    if let Some((_, s)) = IRREGULAR.iter().find(|(p, _)| *p == word) {
        return (*s).to_owned();
    }
    let n = word.len();
    if n <= 3 || word.ends_with("ss") || word.ends_with("us") || word.ends_with("is") {
        return word.to_owned();
    }
    if let Some(stem) = word.strip_suffix("ies") {
        return format!("{stem}y");
    }
    for suffix in ["ches", "shes", "xes", "zes", "sses"] {
        if word.ends_with(suffix) {
            return word[..n - 2].to_owned();
        }
    }
    word.strip_suffix('s').unwrap_or(word).to_owned()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn head(p: &str) -> String {
        parse_phrase(p).map(|q| q.name.head).unwrap_or_default()
    }

    #[test]
    fn head_noun_without_articles_and_relations() {
        assert_eq!(head("the blue chair near the window"), "chair");
        assert_eq!(head("a lamp on the table"), "lamp");
        assert_eq!(head("the pillow closest to the door"), "pillow");
        assert_eq!(head("the rug between the sofa and the tv"), "rug");
        assert_eq!(head("the cup in front of the sink"), "cup");
        assert_eq!(head("Chair."), "chair");
        assert_eq!(head("the orange"), "orange");
        assert!(parse_phrase("the").is_none());
        assert!(parse_phrase("").is_none());
        assert!(parse_phrase("on the table").is_none());
    }

    #[test]
    fn plurals_and_synonyms_fold() {
        assert_eq!(head("the shelves"), "shelf");
        assert_eq!(head("boxes"), "box");
        assert_eq!(head("the benches"), "bench");
        assert_eq!(head("all chairs"), "chair");
        assert_eq!(head("the couch"), "sofa");
        assert_eq!(head("the television"), "tv");
        assert_eq!(head("the refrigerator"), "fridge");
        assert_eq!(head("the trash can by the desk"), "bin");
        assert_eq!(head("potted plants"), "plant");
        assert_eq!(head("the glass"), "glass");
        assert_eq!(
            LabelName::of_label("Potted Plant").map(|l| l.head),
            Some("plant".into())
        );
        assert_eq!(
            LabelName::of_label("trash_can").map(|l| l.head),
            Some("bin".into())
        );
    }

    #[test]
    fn colour_and_size_words() {
        let q = parse_phrase("the small grey coffee table").unwrap();
        assert_eq!(q.colours, vec!["grey"]);
        assert_eq!(q.size, Some(SizeWord::Small));
        assert_eq!(q.display, "coffee table");
        assert_eq!(q.name.modifiers, vec!["coffee".to_string()]);
        assert_eq!(
            parse_phrase("the tallest lamp").unwrap().size,
            Some(SizeWord::Tall)
        );
    }

    #[test]
    fn multi_word_labels_match_by_head_and_scene_modifiers() {
        let vocab = vec!["coffee".to_string(), "dining".to_string()];
        let coffee = LabelName::of_label("coffee table").unwrap();
        let dining = LabelName::of_label("dining table").unwrap();
        let plain = LabelName::of_label("table").unwrap();
        let q = |p: &str| parse_phrase(p).unwrap().name;
        assert!(coffee.matches(&q("the table"), &vocab));
        assert!(dining.matches(&q("a table"), &vocab));
        assert!(coffee.matches(&q("the coffee table"), &vocab));
        assert!(!dining.matches(&q("the coffee table"), &vocab));
        assert!(!plain.matches(&q("the coffee table"), &vocab));
        // Words no label uses are ignored.
        assert!(plain.matches(&q("the wooden table"), &vocab));
        assert!(!plain.matches(&q("the chair"), &vocab));
    }
}
