//! The detector's vocabulary for one question: a prior of 100 common indoor classes
//! (`data/vocab_prior100.txt`, the paper's "prior of 100 indoor classes"), the classes
//! `expand_vocab` added, and the per-class admission thresholds `verify_present` lowered.
//!
//! A phrase names a class through the label matcher: "the plant in a pot" is `potted plant` when the
//! matcher says so, and adds nothing. A phrase that holds a held class's words and more ("office
//! chair", "printer stand") is added as its own class for an open-vocabulary detector, whatever the
//! matcher says: the question draws that distinction. A phrase with no matching class adds its own noun phrase (an
//! open-vocabulary detector takes any class); with a vocabulary fixed at export the phrase maps onto
//! the nearest baked class, or is refused.

use std::collections::BTreeMap;

use crate::contract::LabelMatcher;
use crate::world::graph::normalise_label;

/// The prior vocabulary, one class per line.
pub const PRIOR_CLASSES: &str = include_str!("../../data/vocab_prior100.txt");

/// The prior as a list.
pub fn prior_classes() -> Vec<String> {
    PRIOR_CLASSES
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_string)
        .collect()
}

/// The simplest matcher: phrases are the same class when equal after
/// [`normalise_label`](crate::world::graph::normalise_label) (case, plural). What a session uses until
/// the wiring hands it a real one.
#[derive(Debug, Clone, Copy, Default)]
pub struct NormalisedMatcher;

impl LabelMatcher for NormalisedMatcher {
    fn name(&self) -> &str {
        "normalised"
    }
    fn similarity(&self, a: &str, b: &str) -> f64 {
        if normalise_label(a) == normalise_label(b) {
            1.0
        } else {
            0.0
        }
    }
    fn threshold(&self) -> f64 {
        1.0
    }
}

/// Words that never name a class on their own.
const STOP: &[&str] = &[
    "the", "a", "an", "any", "some", "every", "all", "each", "this", "that", "these", "those",
    "my", "please", "find", "there", "is", "are", "of", "how", "many",
];

/// Prepositions: a phrase with one ("the plant in a pot") describes its class rather than narrowing
/// a word of it, and is left to the matcher.
const PREPOSITIONS: &[&str] = &[
    "in", "on", "with", "of", "for", "by", "at", "from", "near", "under", "beside", "behind",
];

/// Whether `phrase` holds the words of `class` and more ("office chair", "table lamp", "printer
/// stand" against "chair", "lamp", "printer"), without a preposition: a narrower class, or
/// another thing the class only qualifies.
fn contains_class(phrase: &str, class: &str) -> bool {
    let p: Vec<String> = phrase.split_whitespace().map(normalise_label).collect();
    let c: Vec<String> = class.split_whitespace().map(normalise_label).collect();
    if c.is_empty() || p.len() <= c.len() || p.iter().any(|w| PREPOSITIONS.contains(&w.as_str())) {
        return false;
    }
    p.windows(c.len()).any(|w| w == c.as_slice())
}

/// The class phrases in a phrase: split at "and", commas and slashes; determiners dropped; lower
/// case. "the sofa and the lamps" -> ["sofa", "lamps"].
pub fn class_phrases(phrase: &str) -> Vec<String> {
    let lower = phrase.to_lowercase().replace([',', '/', ';'], " and ");
    lower
        .split(" and ")
        .map(|part| {
            part.split_whitespace()
                .filter(|w| !STOP.contains(w))
                .map(|w| w.trim_matches(|c: char| !c.is_alphanumeric() && c != '-'))
                .filter(|w| !w.is_empty())
                .collect::<Vec<_>>()
                .join(" ")
        })
        .filter(|p| !p.is_empty())
        .collect()
}

/// How one class phrase met the vocabulary.
#[derive(Debug, Clone, PartialEq)]
pub enum Placement {
    /// Already in the vocabulary as this class (similarity given).
    Present { class: String, similarity: f64 },
    /// Added as a new class.
    Added { class: String },
    /// A fixed vocabulary has no class close to it.
    Refused { phrase: String },
}

/// The vocabulary and its thresholds.
#[derive(Debug, Clone, PartialEq)]
pub struct Vocabulary {
    prior: Vec<String>,
    added: Vec<String>,
    /// Lowered admission thresholds, by class.
    lowered: BTreeMap<String, f64>,
}

impl Vocabulary {
    pub fn new(prior: Vec<String>) -> Self {
        Vocabulary {
            prior,
            added: Vec::new(),
            lowered: BTreeMap::new(),
        }
    }

    /// Every class, prior first.
    pub fn classes(&self) -> Vec<String> {
        let mut v = self.prior.clone();
        v.extend(self.added.iter().cloned());
        v
    }

    /// The classes `expand_vocab` added this question.
    pub fn added(&self) -> &[String] {
        &self.added
    }

    /// Back to the prior (a new question).
    pub fn reset(&mut self) {
        self.added.clear();
        self.lowered.clear();
    }

    /// The admission threshold of `class`: `default` unless `verify_present` lowered it.
    pub fn admission(&self, class: &str, default: f64) -> f64 {
        self.lowered.get(class).copied().unwrap_or(default)
    }

    /// The lowest admission threshold of any class (what the detector must report down to).
    pub fn lowest_admission(&self, default: f64) -> f64 {
        self.lowered.values().copied().fold(default, f64::min)
    }

    /// Lower `class`'s admission threshold to `threshold` (never raises it).
    pub fn lower(&mut self, class: &str, threshold: f64) {
        let t = self.lowered.entry(class.to_string()).or_insert(threshold);
        *t = t.min(threshold);
    }

    /// Place each class phrase of `phrase`: matched to a class already held, else added (open
    /// vocabulary), else refused (`fixed`: only classes in `fixed_classes` exist, and a phrase
    /// matched to one of them that is not yet active is activated).
    pub fn place(
        &mut self,
        phrase: &str,
        matcher: &dyn LabelMatcher,
        fixed_classes: Option<&[String]>,
    ) -> Vec<Placement> {
        let mut out = Vec::new();
        for part in class_phrases(phrase) {
            let current = self.classes();
            // An open-vocabulary detector tells an "office chair" from a "chair" and a "printer
            // stand" from a "printer"; a text encoder puts them above its threshold all the same,
            // and mapping them onto the held class would blur the very distinction the question
            // draws. Such a phrase is a class of its own.
            let held = current
                .iter()
                .any(|c| normalise_label(c) == normalise_label(&part));
            if fixed_classes.is_none() && !held && current.iter().any(|c| contains_class(&part, c))
            {
                self.added.push(part.clone());
                out.push(Placement::Added { class: part });
                continue;
            }
            if let Some((i, s)) = matcher.best_match(&part, &current) {
                out.push(Placement::Present {
                    class: current[i].clone(),
                    similarity: s,
                });
                continue;
            }
            match fixed_classes {
                None => {
                    self.added.push(part.clone());
                    out.push(Placement::Added { class: part });
                }
                Some(baked) => match matcher.best_match(&part, baked) {
                    Some((i, _)) => {
                        let class = baked[i].clone();
                        if !self.classes().contains(&class) {
                            self.added.push(class.clone());
                        }
                        out.push(Placement::Added { class });
                    }
                    None => out.push(Placement::Refused { phrase: part }),
                },
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exact words only: enough to test placement without a model.
    struct Exact;
    impl LabelMatcher for Exact {
        fn name(&self) -> &str {
            "exact"
        }
        fn similarity(&self, a: &str, b: &str) -> f64 {
            if a == b { 1.0 } else { 0.0 }
        }
        fn threshold(&self) -> f64 {
            0.5
        }
    }

    #[test]
    fn the_prior_holds_one_hundred_distinct_classes() {
        let p = prior_classes();
        assert_eq!(p.len(), 100);
        let set: std::collections::BTreeSet<_> = p.iter().collect();
        assert_eq!(set.len(), 100);
    }

    #[test]
    fn phrases_split_into_classes() {
        assert_eq!(
            class_phrases("the sofa and the lamps, a TV"),
            vec!["sofa", "lamps", "tv"]
        );
        assert!(class_phrases("the").is_empty());
    }

    /// Everything is the same class: a text encoder's view of "office chair" and "chair".
    struct Lenient;
    impl LabelMatcher for Lenient {
        fn name(&self) -> &str {
            "lenient"
        }
        fn similarity(&self, a: &str, b: &str) -> f64 {
            if a == b { 1.0 } else { 0.8 }
        }
        fn threshold(&self) -> f64 {
            0.7
        }
    }

    #[test]
    fn narrower_phrases_are_classes_of_their_own() {
        let mut v = Vocabulary::new(vec!["chair".into(), "printer".into(), "plant".into()]);
        let p = v.place("office chairs and a printer stand", &Lenient, None);
        assert_eq!(
            p,
            vec![
                Placement::Added {
                    class: "office chairs".into()
                },
                Placement::Added {
                    class: "printer stand".into()
                }
            ]
        );
        // A held class, a description with a preposition, and a synonym go to the matcher.
        let p = v.place("chair, plant in a pot, seat", &Lenient, None);
        assert!(
            p.iter().all(|x| matches!(x, Placement::Present { .. })),
            "{p:?}"
        );
        // With a vocabulary fixed at export there is nothing to add.
        let baked = vec!["chair".to_string()];
        let mut f = Vocabulary::new(vec!["chair".into()]);
        assert!(matches!(
            f.place("office chair", &Lenient, Some(&baked))[0],
            Placement::Present { .. }
        ));
    }

    #[test]
    fn placement_adds_matches_and_refuses() {
        let mut v = Vocabulary::new(vec!["chair".into(), "table".into()]);
        let p = v.place("the chair and a fire extinguisher", &Exact, None);
        assert_eq!(
            p,
            vec![
                Placement::Present {
                    class: "chair".into(),
                    similarity: 1.0
                },
                Placement::Added {
                    class: "fire extinguisher".into()
                }
            ]
        );
        assert_eq!(v.added(), ["fire extinguisher".to_string()]);
        let baked = vec!["chair".to_string(), "dog".to_string()];
        let mut f = Vocabulary::new(vec!["chair".into()]);
        assert_eq!(
            f.place("dog and unicorn", &Exact, Some(&baked)),
            vec![
                Placement::Added {
                    class: "dog".into()
                },
                Placement::Refused {
                    phrase: "unicorn".into()
                }
            ]
        );
        v.lower("chair", 0.15);
        v.lower("chair", 0.3);
        assert_eq!(v.admission("chair", 0.4), 0.15);
        assert_eq!(v.admission("table", 0.4), 0.4);
        assert_eq!(v.lowest_admission(0.4), 0.15);
        v.reset();
        assert!(v.added().is_empty());
        assert_eq!(v.admission("chair", 0.4), 0.4);
    }
}
