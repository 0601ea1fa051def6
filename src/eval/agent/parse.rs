//! The scripted agent's parser: a small grammar over the challenge's question language, not a
//! list of known sentences. It turns a question into a [`Plan`]: its kind, its clauses in order,
//! and the referring expressions they name with their relations.
//!
//! # Grammar
//!
//! The question is lower-cased and split into words; `,` `;` `:` and dashes are clause commas,
//! `.` `?` `!` sentence stops (both also separate clauses). `that's` / `where's` / `what's` become
//! two words; `dont` is `don't`. A leading "please", "can you", "could you" ... is skipped.
//!
//! ```text
//! question    := count | find | instruction | refexpr            (the last: a bare object reference)
//! count       := ("how many" ["of"] | "count" ["the number of" | "how many"] | "what is the number of"
//!                 | "tell me how many" | ...) refexpr filler* scope? END        (the target is plural)
//! find        := ("find" | "locate" | "identify" | "where is" | "show me" | "point to" | "select"
//!                 | "pick out" | "look for" | "which" | ...) refexpr END
//! instruction := connector* clause participle* ((sep | connector)+ clause participle*)* END
//! sep         := "," | "." | ";" | "and" | "then" | "and then" | "but"    (a verb may also follow directly)
//! connector   := "first" | "next" | "then" | "finally" | "after that" | "afterwards" | "lastly" | ...
//! clause      := go-verb ("to" | "up to" | "over to")            refexpr            -> go_to
//!              | go-verb ("near" | "close to" | "next to" | "beside" | "towards") refexpr -> go_near
//!              | "approach" refexpr                                                 -> go_near
//!              | "reach" | "visit" refexpr                                          -> go_to
//!              | stop-verb ("at" | "by" | "near" | "next to" | "in front of" | "beside" | ...) refexpr
//!                                                                                   -> stop_at
//!              | ("take" | "follow" | "use") path-noun between-objects [to-tail]   -> pass_between
//!              | ("take" | "follow" | "use") path-noun ("near" | "by" | "past" ...) refexpr [to-tail]
//!                                                                                   -> pass_near
//!              | ("pass" | go-verb) ["through the space" | "in"] "between" between-objects [to-tail]
//!              | ("pass" | go-verb) ("by" | "near" | "past" | "close to" ...) refexpr [to-tail]
//!              | "pass" refexpr [to-tail]                                           -> pass_near
//!              | "avoid" [gerund] avoid-target
//!              | ("don't" | "do not" | "never") go-verb ("between" ... | "near" ...) -> avoid_*
//!              | ("stay away from" | "keep away from" | "steer clear of" | ...) avoid-target
//!              | "to" refexpr                           (a verbless "and then to the X")  -> go_to
//! to-tail     := ("to" | "on the way to" | "on your way to") refexpr                -> go_to
//! avoid-target:= [path-noun] "between" between-objects -> avoid_between
//!              | [path-noun] ("near" | "by" | "around" | "past" | ...) refexpr -> avoid_near
//!              | refexpr                                                      -> avoid_near
//! participle  := [","] ("avoiding" | "while avoiding" | "without" | "staying away from" ...) avoid-target
//!              | [","] ("passing" | "going" | "via" | "by passing" | "through" | "by taking" ...)
//!                  (pass forms above)       (inserted before the destination it leads to)
//! path-noun   := "the" ("path" | "route" | "way" | "area" | "space" | "gap" | "passage" | ...)
//!                  (only when a relation word follows: "the area rug" is an object)
//! between-objects := refexpr "and" refexpr | plural-refexpr     ("the two tables": both objects)
//! refexpr     := np relation*
//! np          := det? number? superlative? (attribute | word)+     (stops at a relation word,
//!                  "and", punctuation, a verb, "to", "from", "in", ...; "of" joins "bottle of water")
//! relation    := filler* ( ("closest to" | "nearest (to)" | "closest") anchor       -> closest
//!              | ("farthest from" | "furthest from" | "farthest away from")  anchor -> farthest
//!              | ("between" | "in between") anchor-a "and" anchor | plural anchor  -> between
//!              | ("on" | "on top of" | "atop" | "upon") anchor                     -> on
//!              | ("under" | "beneath" | "below" | "underneath") anchor             -> under
//!              | ("above" | "over") anchor                                         -> above
//!              | ("near" | "by" | "beside" | "next to" | "close to" | "around") anchor    -> near
//!              | ("with" | "has" | "have" | "having") anchor [("on" | "on top of") ("it" | "them")]
//!                                                                                  -> with )
//! filler      := "that" | "which" | "is" | "are" | "located" | "sitting" | "placed" | "there" | ...
//! anchor      := np                     (no relations of its own, see attachment below)
//! ```
//!
//! # Decisions
//! * **Attachment is flat**: every relation after a noun phrase belongs to the outermost referent,
//!   so "the pillow on the sofa closest to the lamp" is the pillow on the sofa *and* the pillow
//!   closest to the lamp (the challenge's questions single out their target this way: "the potted
//!   plant on the kitchen island that is closest to the fridge"). Anchors carry no relations,
//!   except the first object of "between A ... and B", which is closed off by the "and".
//!   Objects a clause names directly ("go near the trash can near the window") take relations.
//! * **"around" is `near`** as a relation ("the chairs around the table"); "go around" is refused.
//! * **"next to" is `near`** (footprints within the near distance), not `closest`: it names a
//!   neighbourhood, and "closest to" is said when a superlative is meant.
//! * **"the two tables"** as the two ends of a "between" gives both objects as the same plural
//!   expression (`a == b`, `plural`): the consumer grounds it once and takes two instances.
//! * `phrase` is the surface noun phrase without article, number, superlative or relations
//!   ("blue chairs"); `head` is the head singularised ("chair"); a count's target is plural.
//! * A participle that passes ("go to the door, passing between the sofa and the table") is placed
//!   before the destination it leads to; keep-outs ("..., avoiding ...") follow in question order
//!   (they hold for the whole instruction).
//! * Refused, never guessed: an unknown verb; a relation word with nothing (or nothing usable)
//!   after it; an empty phrase; a pronoun or "one" as the head ("the red one"); relations the tools
//!   cannot resolve ("behind", "in front of", "left of", "inside", "in the kitchen", "opposite");
//!   a superlative with no anchor ("the nearest chair", meaning nearest the robot); a clause with
//!   no verb ("go to the sofa and the table"); ordinals ("the second chair").

use std::io::{BufRead, Write};

use super::plan::{Action, Clause, ParseError, Plan, RefExpr, Relation};
use crate::eval::corpus::QuestionKind;

/// Parse one question into a [`Plan`], or say where the grammar stopped.
pub fn parse(question: &str) -> Result<Plan, ParseError> {
    let mut p = Parser {
        toks: tokenise(question),
        pos: 0,
    };
    p.skip_stops();
    if p.is_end() {
        return p.err("empty question");
    }
    p.skip_politeness();
    if p.eat_any(COUNT_STARTS).is_some() {
        let target = p.parse_count()?;
        return Ok(Plan {
            kind: QuestionKind::Numerical,
            clauses: vec![Clause {
                action: Action::Count,
                objects: vec![target],
            }],
        });
    }
    let find = if p.eat(&["which", "of", "the"]) || p.eat(&["which", "of"]) {
        Some(p.parse_find(Some(false))?)
    } else if p.eat(&["which"])
        || p.eat_any(FIND_STARTS).is_some()
        // A bare object reference: "The pillow on the sofa closest to the lamp."
        || p
            .word(0)
            .is_some_and(|w| is_det(w) || is_attribute(w) || number(w).is_some())
    {
        Some(p.parse_find(None)?)
    } else {
        None
    };
    if let Some(target) = find {
        return Ok(Plan {
            kind: QuestionKind::ObjectReference,
            clauses: vec![Clause {
                action: Action::Find,
                objects: vec![target],
            }],
        });
    }
    let clauses = p.parse_instruction()?;
    Ok(Plan {
        kind: QuestionKind::InstructionFollowing,
        clauses,
    })
}

/// `embodied-nav-mcp eval parse`: one question per input line (blank lines skipped), one JSON line
/// out for each: the [`Plan`], or `{"error": ..., "at": ..., "question": ...}`. Returns
/// (parsed, failed).
pub fn parse_lines(input: impl BufRead, mut output: impl Write) -> std::io::Result<(usize, usize)> {
    let (mut parsed, mut failed) = (0, 0);
    for line in input.lines() {
        let line = line?;
        let question = line.trim();
        if question.is_empty() {
            continue;
        }
        let json = match parse(question) {
            Ok(plan) => {
                parsed += 1;
                serde_json::to_string(&plan)
            }
            Err(e) => {
                failed += 1;
                serde_json::to_string(&serde_json::json!({
                    "error": e.message,
                    "at": e.at,
                    "question": question,
                }))
            }
        }
        .map_err(std::io::Error::other)?;
        writeln!(output, "{json}")?;
    }
    output.flush()?;
    Ok((parsed, failed))
}

// ---------------------------------------------------------------------------------------------
// Word lists. Multi-word entries are matched word by word; longer entries come first.

const POLITENESS: &[&str] = &[
    "please",
    "kindly",
    "can you",
    "could you",
    "would you",
    "will you",
    "i want you to",
    "i need you to",
    "i would like you to",
    "i'd like you to",
    "robot",
];

const COUNT_STARTS: &[&str] = &[
    "how many",
    "count the total number of",
    "count the number of",
    "count how many",
    "count",
    "what is the total number of",
    "what is the number of",
    "what is the count of",
    "tell me how many",
    "tell me the number of",
    "determine how many",
    "determine the number of",
    "give me the number of",
    "give the number of",
    "find the number of",
    "find out how many",
    "find how many",
    "report how many",
    "report the number of",
];

const FIND_STARTS: &[&str] = &[
    "find me",
    "find",
    "locate",
    "identify",
    "where is",
    "where are",
    "show me",
    "show",
    "point to",
    "point at",
    "point out",
    "select",
    "pick out",
    "pick",
    "choose",
    "highlight",
    "mark",
    "look for",
    "search for",
    "spot",
    "indicate",
    "detect",
];

const CONNECTORS: &[&str] = &[
    "and then",
    "and finally",
    "and lastly",
    "and",
    "then",
    "first",
    "firstly",
    "finally",
    "lastly",
    "last",
    "after that",
    "after this",
    "afterwards",
    "afterward",
    "subsequently",
    "eventually",
    "also",
    "now",
    "once there",
    "from there",
    "second",
    "secondly",
    "third",
    "thirdly",
    "but",
    "to finish",
    "in the end",
    "at the end",
    "please",
];

const GO_VERBS: &[&str] = &[
    "make your way",
    "go back",
    "go",
    "move",
    "navigate",
    "head",
    "walk",
    "drive",
    "travel",
    "proceed",
    "get",
    "come",
    "run",
    "roll",
    "continue",
    "return",
    "advance",
];

/// Adverbs a go-verb may carry before its preposition ("go over to", "head straight to").
const GO_ADVERBS: &[&str] = &[
    "over", "up", "back", "straight", "directly", "right", "forward", "on",
];

const GO_TO: &[&str] = &["to", "into", "onto"];
const GO_NEAR: &[&str] = &[
    "up close to",
    "close to",
    "closer to",
    "near to",
    "near",
    "next to",
    "beside",
    "towards",
    "toward",
];
const STOP_VERBS: &[&str] = &[
    "come to a stop",
    "come to a halt",
    "come to rest",
    "end your route",
    "end your path",
    "end your trip",
    "end the route",
    "finish your route",
    "finish your path",
    "end up",
    "finish up",
    "stop",
    "end",
    "finish",
    "halt",
    "park",
    "wait",
];
const STOP_PREPS: &[&str] = &[
    "in front of",
    "right next to",
    "next to",
    "close to",
    "near to",
    "at",
    "by",
    "near",
    "beside",
    "alongside",
];
/// "the path" and its kin, when a relation word follows: "take the path between", "avoid the area
/// near".
const PATH_NOUNS: &[&str] = &[
    "path",
    "route",
    "way",
    "area",
    "space",
    "gap",
    "passage",
    "passageway",
    "corridor",
    "region",
    "zone",
    "vicinity",
    "aisle",
    "lane",
    "opening",
];
const BETWEEN: &[&str] = &["in between", "between"];
const PASS_NEAR_PREPS: &[&str] = &[
    "close to",
    "next to",
    "near to",
    "near",
    "by",
    "past",
    "beside",
    "alongside",
    "along",
];
const AVOID_NEAR_PREPS: &[&str] = &[
    "close to",
    "next to",
    "near to",
    "near",
    "by",
    "past",
    "beside",
    "alongside",
    "around",
    "of",
    "to",
];
const GERUNDS: &[&str] = &[
    "going",
    "passing",
    "walking",
    "moving",
    "driving",
    "travelling",
    "traveling",
    "getting",
    "coming",
    "heading",
    "crossing",
    "touching",
    "hitting",
    "entering",
];
const NEGATIONS: &[&str] = &["do not", "don't", "never", "please don't", "please do not"];
const KEEP_AWAY: &[&str] = &[
    "stay far away from",
    "keep far away from",
    "stay away from",
    "keep away from",
    "stay clear of",
    "keep clear of",
    "steer clear of",
    "stay far from",
    "keep far from",
    "keep your distance from",
    "keep a distance from",
    "keep distance from",
    "stay out of",
    "keep out of",
];
const AVOIDING: &[&str] = &[
    "while avoiding",
    "and avoiding",
    "avoiding",
    "while staying away from",
    "staying away from",
    "keeping away from",
    "staying clear of",
    "keeping clear of",
    "steering clear of",
    "while keeping away from",
    "without",
];
const PASSING: &[&str] = &[
    "while passing",
    "by passing",
    "passing",
    "by going",
    "going",
    "by taking",
    "taking",
    "by using",
    "using",
    "by way of",
    "via",
    "through",
];
const CLOSEST: &[&str] = &[
    "the closest to",
    "the nearest to",
    "closest to",
    "nearest to",
    "closest",
    "nearest",
];
const FARTHEST: &[&str] = &[
    "the farthest away from",
    "the furthest away from",
    "the farthest from",
    "the furthest from",
    "farthest away from",
    "furthest away from",
    "farthest from",
    "furthest from",
    "most distant from",
    "the most distant from",
];
const ON: &[&str] = &["on top of", "on", "atop", "upon"];
const UNDER: &[&str] = &["under", "beneath", "below", "underneath"];
const ABOVE: &[&str] = &["above", "over"];
const NEAR: &[&str] = &[
    "right next to",
    "next to",
    "near to",
    "close to",
    "adjacent to",
    "near",
    "by",
    "beside",
    "alongside",
    "around",
];
const WITH: &[&str] = &[
    "with",
    "has",
    "have",
    "having",
    "holding",
    "supporting",
    "carrying",
];
const WITH_TAILS: &[&str] = &[
    "on top of it",
    "on top of them",
    "on top",
    "on it",
    "on them",
    "on its top",
    "on their top",
    "sitting on it",
    "sitting on them",
    "resting on it",
    "resting on them",
    "placed on it",
    "placed on them",
    "lying on it",
    "lying on them",
    "on its surface",
];
/// Words that may sit between a noun phrase and its relation ("that is", "which are located").
const FILLERS: &[&str] = &[
    "can be found",
    "can be seen",
    "can you see",
    "can you find",
    "do you see",
    "do you find",
    "you can see",
    "that",
    "which",
    "who",
    "is",
    "are",
    "sits",
    "sit",
    "stands",
    "stand",
    "lies",
    "lie",
    "rests",
    "rest",
    "located",
    "placed",
    "positioned",
    "situated",
    "sitting",
    "standing",
    "lying",
    "resting",
    "found",
    "kept",
    "hanging",
    "mounted",
    "there",
    "exist",
    "appear",
    "be",
];
/// Scope phrases a count or find may carry; they add nothing the tools use.
const SCOPES: &[&str] = &[
    "in the whole room",
    "in the whole scene",
    "in the room",
    "in this room",
    "in the scene",
    "in this scene",
    "in the house",
    "in the environment",
    "in the space",
    "in total",
    "in all",
    "altogether",
    "overall",
];
/// Relation words the tools cannot resolve: refused with a message, never approximated.
const UNSUPPORTED: &[&str] = &[
    "in front of",
    "to the left of",
    "to the right of",
    "on the left of",
    "on the right of",
    "on the left side of",
    "on the right side of",
    "to the left side of",
    "to the right side of",
    "left of",
    "right of",
    "across from",
    "behind",
    "opposite",
    "facing",
    "inside",
    "in",
    "within",
    "against",
    "beyond",
    "outside",
    "into",
];

const COLOURS: &[&str] = &[
    "red",
    "blue",
    "green",
    "yellow",
    "white",
    "black",
    "brown",
    "grey",
    "gray",
    "orange",
    "purple",
    "pink",
    "beige",
    "silver",
    "golden",
    "gold",
    "tan",
    "cream",
    "navy",
    "teal",
    "turquoise",
    "maroon",
    "violet",
    "cyan",
    "magenta",
    "ivory",
];
/// Size words, with their comparatives and superlatives ("the largest table", "the smaller
/// chair"): among a handful of instances each names the extreme one, which is how the corpus and the
/// VLM read them.
const SIZES: &[&str] = &[
    "large", "larger", "largest", "big", "bigger", "biggest", "small", "smaller", "smallest",
    "little", "tall", "taller", "tallest", "short", "shorter", "shortest", "huge", "tiny",
];
/// What a size word asks of a class's instances: the largest or the smallest, by volume or by
/// height.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SizeSense {
    pub largest: bool,
    pub by_height: bool,
}

/// The sense of a size word ("large", "tallest", "tiny"), `None` for any other word.
pub fn size_sense(word: &str) -> Option<SizeSense> {
    let w = word.trim().to_lowercase();
    if !SIZES.contains(&w.as_str()) {
        return None;
    }
    let starts = |p: &str| w.starts_with(p);
    Some(SizeSense {
        largest: !(starts("small") || starts("short") || w == "little" || w == "tiny"),
        by_height: starts("tall") || starts("short"),
    })
}

/// Object names that begin with an ordinal word ("first aid kit"): nouns, not ordinals.
const ORDINAL_COMPOUNDS: &[&str] = &["first aid"];
const SHADES: &[&str] = &["light", "dark", "pale", "bright"];
const DETS: &[&str] = &["the", "a", "an", "this", "that", "any", "each", "every"];
const PLURAL_DETS: &[&str] = &[
    "all of the",
    "both of the",
    "some of the",
    "all the",
    "both the",
    "these",
    "those",
    "all",
    "both",
    "several",
    "multiple",
    "many",
    "some",
];
const NUMBERS: &[&str] = &[
    "zero", "one", "two", "three", "four", "five", "six", "seven", "eight", "nine", "ten",
    "eleven", "twelve",
];
const PRONOUN_HEADS: &[&str] = &[
    "it",
    "them",
    "one",
    "ones",
    "this",
    "that",
    "these",
    "those",
    "there",
    "here",
    "something",
    "anything",
];
const ORDINALS: &[&str] = &[
    "first", "second", "third", "fourth", "fifth", "last", "next", "other", "same",
];

/// Words that end a noun phrase (relation words, conjunctions, prepositions, verbs).
fn is_head_stop(w: &str) -> bool {
    const STOPS: &[&str] = &[
        "and",
        "or",
        "but",
        "nor",
        "then",
        "while",
        "before",
        "after",
        "without",
        "via",
        "if",
        "when",
        "so",
        "than",
        "as",
        "that",
        "which",
        "who",
        "where",
        "is",
        "are",
        "was",
        "were",
        "be",
        "could",
        "do",
        "does",
        "don't",
        "should",
        "will",
        "would",
        "not",
        "there",
        "here",
        "please",
        "to",
        "from",
        "at",
        "in",
        "of",
        "on",
        "onto",
        "upon",
        "atop",
        "into",
        "under",
        "beneath",
        "below",
        "underneath",
        "above",
        "over",
        "near",
        "by",
        "beside",
        "besides",
        "next",
        "close",
        "closest",
        "nearest",
        "closer",
        "nearer",
        "farthest",
        "furthest",
        "most",
        "between",
        "with",
        "has",
        "have",
        "having",
        "holding",
        "supporting",
        "carrying",
        "alongside",
        "adjacent",
        "behind",
        "opposite",
        "facing",
        "inside",
        "within",
        "outside",
        "against",
        "along",
        "around",
        "beyond",
        "past",
        "through",
        "toward",
        "towards",
        "across",
        "left",
        "right",
        "go",
        "move",
        "navigate",
        "walk",
        "drive",
        "travel",
        "proceed",
        "approach",
        "avoid",
        "pass",
        "take",
        "stay",
        "keep",
        "stop",
        "finally",
        "first",
        "avoiding",
        "passing",
        "going",
        "staying",
        "keeping",
        "taking",
        "using",
        "heading",
        "moving",
        "walking",
        "stopping",
        "ending",
        "sits",
        "sit",
        "stands",
        "stand",
        "lies",
        "lie",
        "rests",
        "rest",
        "located",
        "placed",
        "positioned",
        "situated",
        "sitting",
        "standing",
        "lying",
        "resting",
        "found",
        "kept",
        "hanging",
        "mounted",
        "exist",
        "appear",
        "altogether",
        "overall",
        "the",
        "a",
        "an",
    ];
    STOPS.contains(&w)
}

fn is_colour(w: &str) -> bool {
    COLOURS.contains(&w)
}

fn is_attribute(w: &str) -> bool {
    is_colour(w) || SIZES.contains(&w)
}

fn is_det(w: &str) -> bool {
    DETS.contains(&w)
        || [
            "these", "those", "all", "both", "several", "multiple", "many", "some",
        ]
        .contains(&w)
}

/// A number word or digits.
fn number(w: &str) -> Option<u32> {
    if let Some(i) = NUMBERS.iter().position(|n| *n == w) {
        return u32::try_from(i).ok();
    }
    if !w.is_empty() && w.len() <= 3 && w.chars().all(|c| c.is_ascii_digit()) {
        return w.parse().ok();
    }
    None
}

/// Whether a noun phrase can start with `w` (so "and w" continues a "between").
fn np_can_start(w: &str) -> bool {
    is_det(w) || is_attribute(w) || number(w).is_some() || !is_head_stop(w)
}

// ---------------------------------------------------------------------------------------------
// Tokens.

#[derive(Debug, Clone, PartialEq)]
enum Tok {
    Word(String),
    Comma,
    Stop(char),
}

fn tokenise(question: &str) -> Vec<Tok> {
    fn flush(cur: &mut String, toks: &mut Vec<Tok>) {
        let w = std::mem::take(cur);
        let w = w.trim_matches(|c| c == '\'' || c == '-');
        if w.is_empty() {
            return;
        }
        let contracted = [
            "that", "where", "what", "it", "there", "here", "who", "which",
        ];
        if w == "dont" {
            toks.push(Tok::Word("don't".into()));
        } else if let Some(stem) = w.strip_suffix("'s")
            && contracted.contains(&stem)
        {
            toks.push(Tok::Word(stem.into()));
            toks.push(Tok::Word("is".into()));
        } else {
            toks.push(Tok::Word(w.into()));
        }
    }
    let mut toks = Vec::new();
    let mut cur = String::new();
    for ch in question.chars() {
        let c = match ch {
            '\u{2019}' | '\u{2018}' => '\'',
            c => c,
        };
        if c.is_alphanumeric() || c == '\'' || c == '-' {
            cur.extend(c.to_lowercase());
            continue;
        }
        flush(&mut cur, &mut toks);
        match c {
            ',' | ';' | ':' | '\u{2013}' | '\u{2014}' => toks.push(Tok::Comma),
            '.' | '?' | '!' => toks.push(Tok::Stop(c)),
            _ => {}
        }
    }
    flush(&mut cur, &mut toks);
    toks
}

// ---------------------------------------------------------------------------------------------
// The parser.

struct Parser {
    toks: Vec<Tok>,
    pos: usize,
}

enum Superlative {
    Closest,
    Farthest,
}

impl Parser {
    fn word(&self, k: usize) -> Option<&str> {
        match self.toks.get(self.pos + k) {
            Some(Tok::Word(w)) => Some(w),
            _ => None,
        }
    }

    fn at(&self, seq: &[&str]) -> bool {
        seq.iter().enumerate().all(|(i, s)| self.word(i) == Some(s))
    }

    fn eat(&mut self, seq: &[&str]) -> bool {
        if self.at(seq) {
            self.pos += seq.len();
            true
        } else {
            false
        }
    }

    /// The first of `options` (each a space-separated word sequence) at the cursor.
    fn match_any(&self, options: &[&'static str]) -> Option<&'static str> {
        options.iter().copied().find(|o| {
            let words: Vec<&str> = o.split(' ').collect();
            self.at(&words)
        })
    }

    fn at_any(&self, options: &[&'static str]) -> bool {
        self.match_any(options).is_some()
    }

    fn eat_any(&mut self, options: &[&'static str]) -> Option<&'static str> {
        let m = self.match_any(options)?;
        self.pos += m.split(' ').count();
        Some(m)
    }

    /// Only sentence stops remain.
    fn is_end(&self) -> bool {
        self.toks[self.pos.min(self.toks.len())..]
            .iter()
            .all(|t| matches!(t, Tok::Stop(_)))
    }

    fn at_sep(&self) -> bool {
        matches!(self.toks.get(self.pos), Some(Tok::Comma | Tok::Stop(_)))
    }

    fn skip_stops(&mut self) {
        while matches!(self.toks.get(self.pos), Some(Tok::Stop(_) | Tok::Comma)) {
            self.pos += 1;
        }
    }

    fn rest(&self) -> String {
        let mut s = String::new();
        for t in &self.toks[self.pos.min(self.toks.len())..] {
            match t {
                Tok::Word(w) => {
                    if !s.is_empty() {
                        s.push(' ');
                    }
                    s.push_str(w);
                }
                Tok::Comma => s.push(','),
                Tok::Stop(c) => s.push(*c),
            }
        }
        s
    }

    fn err<T>(&self, message: impl Into<String>) -> Result<T, ParseError> {
        Err(ParseError {
            message: message.into(),
            at: self.rest(),
        })
    }

    fn skip_politeness(&mut self) {
        while self.eat_any(POLITENESS).is_some() {}
    }

    fn expect_end(&mut self, what: &str) -> Result<(), ParseError> {
        self.eat(&["please"]);
        if self.is_end() {
            Ok(())
        } else {
            self.err(format!("unexpected words after the {what}"))
        }
    }

    // --- noun phrases ------------------------------------------------------------------------

    /// det? number? superlative? (attribute | word)+ ; returns the phrase and a prenominal
    /// superlative ("the closest chair to ...") when `allow_superlative`.
    fn parse_np(
        &mut self,
        allow_superlative: bool,
    ) -> Result<(RefExpr, Option<Superlative>), ParseError> {
        let mut plural_hint = false;
        let mut singular_hint = false;
        if self.eat_any(PLURAL_DETS).is_some() {
            plural_hint = true;
        } else {
            self.eat_any(DETS);
        }
        if let Some(n) = self.word(0).and_then(number) {
            // "one of the chairs" is refused below ("one" as the head), as is "the 2".
            if !(n == 1 && self.at(&["one", "of"])) {
                self.pos += 1;
                if n == 1 {
                    singular_hint = true;
                } else {
                    plural_hint = true;
                }
            }
        }
        if self.word(0).is_some_and(|w| ["left", "right"].contains(&w))
            && self.word(1).is_some_and(|w| !is_head_stop(w) && w != "of")
        {
            return self.err(
                "left and right depend on a viewpoint the tools do not resolve; name a landmark \
                 (\"closest to the X\", \"between the X and the Y\")",
            );
        }
        if self.word(0).is_some_and(|w| ORDINALS.contains(&w))
            && self.word(1).is_some_and(|w| !is_head_stop(w))
            && !self.at_any(ORDINAL_COMPOUNDS)
        {
            return self.err("ordinals are not resolved by the tools");
        }
        let superlative = if !allow_superlative {
            None
        } else if self.eat_any(&["closest", "nearest"]).is_some() {
            Some(Superlative::Closest)
        } else if self
            .eat_any(&["farthest", "furthest", "most distant"])
            .is_some()
        {
            Some(Superlative::Farthest)
        } else {
            None
        };
        let mut phrase: Vec<String> = Vec::new();
        let mut attributes: Vec<String> = Vec::new();
        let mut head: Vec<String> = Vec::new();
        // Index in `head` of the noun before "of" ("bottle of water").
        let mut of_noun: Option<usize> = None;
        while let Some(w) = self.word(0).map(str::to_owned) {
            if w == "of" && !head.is_empty() && of_noun.is_none() {
                match self.word(1) {
                    Some(n) if !is_head_stop(n) && !is_det(n) => {
                        of_noun = Some(head.len() - 1);
                        head.push(w.clone());
                        phrase.push(w);
                        self.pos += 1;
                        continue;
                    }
                    _ => break,
                }
            }
            // "can" ends the phrase only as a verb ("can be found"): "trash can" is an object.
            let can_verb = w == "can"
                && self
                    .word(1)
                    .is_some_and(|n| ["be", "you", "i", "we"].contains(&n));
            // "the standing lamp": a participle first in the phrase is a modifier.
            let modifier = head.is_empty()
                && phrase.is_empty()
                && [
                    "sitting", "standing", "lying", "hanging", "mounted", "found",
                ]
                .contains(&w.as_str());
            // "stand" / "rest" end the phrase only as verbs ("stands on"): "TV stand" is an object.
            let noun_verb = ["stand", "stands", "rest", "rests"].contains(&w.as_str())
                && !self.word(1).is_some_and(|n| {
                    [
                        "on",
                        "near",
                        "by",
                        "beside",
                        "next",
                        "close",
                        "under",
                        "beneath",
                        "below",
                        "underneath",
                        "above",
                        "over",
                        "between",
                        "in",
                        "at",
                        "against",
                        "behind",
                        "closest",
                        "nearest",
                        "farthest",
                        "furthest",
                        "atop",
                        "upon",
                        "alongside",
                        "around",
                        "opposite",
                    ]
                    .contains(&n)
                });
            // "first aid kit": an ordinal word that begins an object's name.
            let compound = self.at_any(ORDINAL_COMPOUNDS);
            if (is_head_stop(&w) && !modifier && !noun_verb && !compound) || can_verb {
                break;
            }
            self.pos += 1;
            if SHADES.contains(&w.as_str()) && self.word(0).is_some_and(is_colour) {
                let colour = self.word(0).unwrap_or_default().to_owned();
                self.pos += 1;
                let a = format!("{w} {colour}");
                phrase.push(a.clone());
                attributes.push(a);
            } else if is_attribute(&w) && head.is_empty() {
                phrase.push(w.clone());
                attributes.push(w);
                // "black and white": a colour conjunction inside the phrase.
                if self.word(0) == Some("and") && self.word(1).is_some_and(is_colour) {
                    phrase.push("and".into());
                    self.pos += 1;
                }
            } else {
                phrase.push(w.clone());
                head.push(w);
            }
        }
        if head.is_empty() {
            // "the orange on the table": the last colour word is the noun.
            match attributes.pop() {
                Some(a) => head.push(a),
                None => return self.err("expected an object"),
            }
        }
        let noun_idx = of_noun.unwrap_or(head.len() - 1);
        if head.len() == 1 && PRONOUN_HEADS.contains(&head[0].as_str()) {
            return self.err(format!(
                "{:?} does not name an object (pronouns and \"one\" are not resolved)",
                head[0]
            ));
        }
        let (singular, was_plural) = singularise(&head[noun_idx]);
        head[noun_idx] = singular;
        Ok((
            RefExpr {
                phrase: phrase.join(" "),
                head: head.join(" "),
                attributes,
                relations: Vec::new(),
                plural: !singular_hint && (plural_hint || was_plural),
            },
            superlative,
        ))
    }

    /// A noun phrase without relations (the anchor of a relation: attachment is flat).
    fn parse_anchor(&mut self) -> Result<RefExpr, ParseError> {
        let (e, _) = self.parse_np(false)?;
        Ok(e)
    }

    /// A noun phrase with its relations (and a prenominal superlative's anchor first).
    fn parse_refexpr(&mut self) -> Result<RefExpr, ParseError> {
        let (mut e, sup) = self.parse_np(true)?;
        if let Some(sup) = sup {
            let anchor = match sup {
                Superlative::Closest if self.eat_any(&["to", "from"]).is_some() => {
                    self.parse_anchor()?
                }
                Superlative::Farthest if self.eat_any(&["from", "away from", "to"]).is_some() => {
                    self.parse_anchor()?
                }
                _ => {
                    return self.err(
                        "a superlative needs an object to measure from (\"the closest X to the Y\")",
                    );
                }
            };
            e.relations.push(match sup {
                Superlative::Closest => Relation::Closest { anchor },
                Superlative::Farthest => Relation::Farthest { anchor },
            });
        }
        self.parse_relations(&mut e)?;
        Ok(e)
    }

    fn skip_fillers(&mut self) {
        loop {
            if self.at(&["the"])
                && self.word(1).is_some_and(|w| {
                    ["closest", "nearest", "farthest", "furthest", "most"].contains(&w)
                })
            {
                self.pos += 1;
                continue;
            }
            if self.eat_any(FILLERS).is_none() {
                break;
            }
        }
    }

    /// relation* after a noun phrase, pushed onto `e.relations` in order.
    fn parse_relations(&mut self, e: &mut RefExpr) -> Result<(), ParseError> {
        loop {
            let save = self.pos;
            let joined = self.eat(&["and"]);
            self.skip_fillers();
            if self.eat_any(SCOPES).is_some() {
                continue;
            }
            match self.try_relation(joined)? {
                Some(r) => e.relations.push(r),
                None => {
                    self.pos = save;
                    return Ok(());
                }
            }
        }
    }

    /// One relation at the cursor, `None` when none starts here.
    fn try_relation(&mut self, after_and: bool) -> Result<Option<Relation>, ParseError> {
        // Not relations: "on the way to", "by the path near", "by passing", "next," ...
        if self.at(&["on", "the", "way"])
            || self.at(&["on", "your", "way"])
            || self.at(&["on", "its", "way"])
        {
            return Ok(None);
        }
        if ["by", "via", "through"].contains(&self.word(0).unwrap_or_default())
            && (self.path_noun_at(1)
                || self
                    .word(1)
                    .is_some_and(|w| GERUNDS.contains(&w) || PASSING.contains(&w) || w == "taking"))
        {
            return Ok(None);
        }
        if after_and
            && self
                .word(0)
                .is_none_or(|w| GO_VERBS.contains(&w) || STOP_VERBS.contains(&w))
        {
            return Ok(None);
        }
        if self.eat_any(FARTHEST).is_some() {
            return Ok(Some(Relation::Farthest {
                anchor: self.parse_anchor()?,
            }));
        }
        if self.at_any(&["closest", "nearest", "the closest", "the nearest"]) {
            self.eat_any(CLOSEST);
            return Ok(Some(Relation::Closest {
                anchor: self.parse_anchor()?,
            }));
        }
        if self.eat_any(BETWEEN).is_some() {
            let (a, b) = self.parse_between(false)?;
            return Ok(Some(Relation::Between { a, b }));
        }
        if self.eat_any(UNDER).is_some() {
            return Ok(Some(Relation::Under {
                anchor: self.parse_anchor()?,
            }));
        }
        if self.eat_any(ABOVE).is_some() {
            return Ok(Some(Relation::Above {
                anchor: self.parse_anchor()?,
            }));
        }
        if self.at_any(UNSUPPORTED) && !self.at_any(SCOPES) {
            let w = self.match_any(UNSUPPORTED).unwrap_or_default();
            return self.err(format!("the relation {w:?} is not resolved by the tools"));
        }
        if self.eat_any(ON).is_some() {
            return Ok(Some(Relation::On {
                anchor: self.parse_anchor()?,
            }));
        }
        if self.eat_any(NEAR).is_some() {
            return Ok(Some(Relation::Near {
                anchor: self.parse_anchor()?,
            }));
        }
        if self.eat_any(WITH).is_some() {
            let object = self.parse_anchor()?;
            self.eat_any(WITH_TAILS);
            return Ok(Some(Relation::With { object }));
        }
        Ok(None)
    }

    /// The two ends of a "between", after the word. `full`: each end takes its own relations
    /// (objects of a pass/avoid clause); otherwise only the first (closed off by "and").
    fn parse_between(&mut self, full: bool) -> Result<(RefExpr, RefExpr), ParseError> {
        let a = self.parse_refexpr_stopping_at_and()?;
        // "between the two sofas and head to the piano": "and" then a verb ends the between.
        let and_np = self.at(&["and"]) && self.word(1).is_some_and(np_can_start) && {
            self.pos += 1;
            let verb = self.at_clause_start();
            self.pos -= 1;
            !verb
        };
        if !and_np {
            if a.plural {
                return Ok((a.clone(), a));
            }
            return self.err("\"between\" needs two objects (\"between the A and the B\")");
        }
        self.pos += 1;
        let b = if full {
            self.parse_refexpr()?
        } else {
            self.parse_anchor()?
        };
        Ok((a, b))
    }

    /// A referring expression whose relations end at "and" (the first end of a "between").
    fn parse_refexpr_stopping_at_and(&mut self) -> Result<RefExpr, ParseError> {
        let (mut e, _) = self.parse_np(false)?;
        loop {
            let save = self.pos;
            self.skip_fillers();
            match self.try_relation(false)? {
                Some(r) => e.relations.push(r),
                None => {
                    self.pos = save;
                    return Ok(e);
                }
            }
        }
    }

    /// "the path" / "the area" ... at word offset `k` (after an optional "the"), followed by a
    /// relation word.
    fn path_noun_at(&self, k: usize) -> bool {
        let k = if self
            .word(k)
            .is_some_and(|w| ["the", "a", "your"].contains(&w))
        {
            k + 1
        } else {
            k
        };
        let Some(noun) = self.word(k) else {
            return false;
        };
        if !PATH_NOUNS.contains(&noun) {
            return false;
        }
        let next = self.word(k + 1).unwrap_or_default();
        [
            "between",
            "in",
            "near",
            "by",
            "past",
            "close",
            "next",
            "beside",
            "alongside",
            "along",
            "around",
            "of",
            "to",
            "that",
        ]
        .contains(&next)
    }

    fn eat_path_noun(&mut self) -> bool {
        if !self.path_noun_at(0) {
            return false;
        }
        if self
            .word(0)
            .is_some_and(|w| ["the", "a", "your"].contains(&w))
        {
            self.pos += 1;
        }
        self.pos += 1;
        // "the path that goes between", "the area that is near"
        self.eat_any(&["that goes", "that runs", "that is"]);
        true
    }

    // --- questions ----------------------------------------------------------------------------

    fn parse_find(&mut self, singular: Option<bool>) -> Result<RefExpr, ParseError> {
        let mut e = self.parse_refexpr()?;
        if singular == Some(false) {
            e.plural = false;
        }
        self.skip_fillers();
        while self.eat_any(SCOPES).is_some() {}
        self.expect_end("object")?;
        Ok(e)
    }

    fn parse_count(&mut self) -> Result<RefExpr, ParseError> {
        self.eat(&["of"]);
        let mut e = self.parse_refexpr()?;
        e.plural = true;
        self.skip_fillers();
        while self.eat_any(SCOPES).is_some() {}
        self.expect_end("objects to count")?;
        Ok(e)
    }

    fn skip_connectors(&mut self) {
        loop {
            if matches!(self.toks.get(self.pos), Some(Tok::Comma | Tok::Stop(_))) {
                self.pos += 1;
                continue;
            }
            if self.at(&["next"]) && !self.at(&["next", "to"]) {
                self.pos += 1;
                continue;
            }
            if self.eat_any(CONNECTORS).is_some() {
                continue;
            }
            break;
        }
    }

    fn at_clause_start(&self) -> bool {
        self.at_any(GO_VERBS)
            || self.at_any(STOP_VERBS)
            || self.at_any(NEGATIONS)
            || self.at_any(KEEP_AWAY)
            || self.at_any(&[
                "avoid", "take", "follow", "use", "pass", "approach", "reach", "visit", "cross",
            ])
    }

    fn parse_instruction(&mut self) -> Result<Vec<Clause>, ParseError> {
        let mut out: Vec<Clause> = Vec::new();
        loop {
            self.skip_connectors();
            if self.is_end() {
                break;
            }
            let start = out.len();
            self.parse_clause(&mut out)?;
            while self.parse_participle(&mut out, start)? {}
            if self.is_end() {
                break;
            }
            if !(self.at_sep() || self.at_any(CONNECTORS) || self.at_clause_start()) {
                return self.err("expected \",\", \"and\" or \"then\" before a new clause");
            }
        }
        if out.is_empty() {
            return self.err("no instruction");
        }
        Ok(out)
    }

    fn clause(action: Action, objects: Vec<RefExpr>) -> Clause {
        Clause { action, objects }
    }

    /// The two objects of a between clause.
    fn between_objects(&mut self) -> Result<Vec<RefExpr>, ParseError> {
        let (a, b) = self.parse_between(true)?;
        Ok(vec![a, b])
    }

    /// After a pass clause: "... to the Y" / "... on the way to the Y" is a go_to.
    fn destination_tail(&mut self, out: &mut Vec<Clause>) -> Result<(), ParseError> {
        if self
            .eat_any(&["on the way to", "on your way to", "on its way to", "to"])
            .is_some()
        {
            let o = self.parse_refexpr()?;
            out.push(Self::clause(Action::GoTo, vec![o]));
        }
        Ok(())
    }

    /// One verb clause, pushed onto `out` (a pass with a "to" tail pushes two).
    fn parse_clause(&mut self, out: &mut Vec<Clause>) -> Result<(), ParseError> {
        if self.eat(&["avoid"]) {
            self.eat_any(GERUNDS);
            let c = self.parse_avoid_target()?;
            out.push(c);
            return Ok(());
        }
        if self.eat_any(NEGATIONS).is_some() {
            if self.eat_any(&["take", "follow", "use"]).is_some() {
                if !self.eat_path_noun() {
                    return self.err("expected \"the path\" after \"take\"");
                }
                let c = self.parse_avoid_target()?;
                out.push(c);
                return Ok(());
            }
            if self
                .eat_any(&["bump into", "run into", "collide with", "touch", "hit"])
                .is_some()
            {
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::AvoidNear, vec![o]));
                return Ok(());
            }
            if self.eat_any(GO_VERBS).is_none() && self.eat_any(&["pass", "cross"]).is_none() {
                return self.err("expected a verb of motion after the negation");
            }
            while self.eat_any(GO_ADVERBS).is_some() {}
            self.eat_any(&["through"]);
            let c = self.parse_avoid_target()?;
            out.push(c);
            return Ok(());
        }
        if self.eat_any(KEEP_AWAY).is_some() {
            let c = self.parse_avoid_target()?;
            out.push(c);
            return Ok(());
        }
        if self.eat_any(&["take", "follow", "use"]).is_some() {
            if !self.eat_path_noun() {
                return self.err("expected \"the path between\" or \"the path near\"");
            }
            if self.eat_any(BETWEEN).is_some() {
                let objects = self.between_objects()?;
                out.push(Self::clause(Action::PassBetween, objects));
            } else if self.eat_any(PASS_NEAR_PREPS).is_some() {
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::PassNear, vec![o]));
            } else if self.eat(&["to"]) {
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::GoTo, vec![o]));
                return Ok(());
            } else {
                return self.err("expected \"between\" or \"near\" after \"the path\"");
            }
            return self.destination_tail(out);
        }
        if self.eat_any(&["pass", "cross"]).is_some() {
            self.eat_any(&["through the space", "through the gap", "through", "right"]);
            if self.eat_any(BETWEEN).is_some() {
                let objects = self.between_objects()?;
                out.push(Self::clause(Action::PassBetween, objects));
            } else {
                self.eat_any(PASS_NEAR_PREPS);
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::PassNear, vec![o]));
            }
            return self.destination_tail(out);
        }
        if self.eat_any(STOP_VERBS).is_some() {
            if self.eat_any(STOP_PREPS).is_none() {
                return self.err("expected \"at\", \"by\" or \"next to\" after the verb");
            }
            let o = self.parse_refexpr()?;
            out.push(Self::clause(Action::StopAt, vec![o]));
            return Ok(());
        }
        if self.eat(&["approach"]) {
            let o = self.parse_refexpr()?;
            out.push(Self::clause(Action::GoNear, vec![o]));
            return Ok(());
        }
        if self.eat_any(&["reach", "visit", "arrive at"]).is_some() {
            let o = self.parse_refexpr()?;
            out.push(Self::clause(Action::GoTo, vec![o]));
            return Ok(());
        }
        if self.eat_any(GO_VERBS).is_some() {
            while self.eat_any(GO_ADVERBS).is_some() {}
            if self.eat_any(GO_TO).is_some() {
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::GoTo, vec![o]));
                return Ok(());
            }
            if self.eat_any(GO_NEAR).is_some() {
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::GoNear, vec![o]));
                return Ok(());
            }
            let through = self.eat(&["through"]);
            if through {
                self.eat_path_noun();
            }
            if self.eat_any(BETWEEN).is_some() {
                let objects = self.between_objects()?;
                out.push(Self::clause(Action::PassBetween, objects));
                return self.destination_tail(out);
            }
            if through {
                return self.err("expected \"between\" after \"through\"");
            }
            if self
                .eat_any(&["past", "by", "alongside", "along"])
                .is_some()
            {
                let o = self.parse_refexpr()?;
                out.push(Self::clause(Action::PassNear, vec![o]));
                return self.destination_tail(out);
            }
            return self.err("expected \"to\", \"near\", \"between\" or \"past\" after the verb");
        }
        if self.eat(&["to"]) {
            let o = self.parse_refexpr()?;
            out.push(Self::clause(Action::GoTo, vec![o]));
            return Ok(());
        }
        self.err("unknown verb")
    }

    /// What an avoid names: the path between two objects, the path near one, or an object.
    fn parse_avoid_target(&mut self) -> Result<Clause, ParseError> {
        self.eat(&["through"]);
        let path = self.eat_path_noun();
        if self.eat_any(BETWEEN).is_some() {
            let objects = self.between_objects()?;
            return Ok(Self::clause(Action::AvoidBetween, objects));
        }
        if self.eat_any(AVOID_NEAR_PREPS).is_some() {
            let o = self.parse_refexpr()?;
            return Ok(Self::clause(Action::AvoidNear, vec![o]));
        }
        if path {
            return self.err("expected \"between\" or \"near\" after the path");
        }
        let o = self.parse_refexpr()?;
        Ok(Self::clause(Action::AvoidNear, vec![o]))
    }

    /// A trailing participle clause ("..., avoiding the path between A and B", "..., passing by
    /// the X"). Returns whether one was parsed.
    fn parse_participle(
        &mut self,
        out: &mut Vec<Clause>,
        clause_start: usize,
    ) -> Result<bool, ParseError> {
        let save = self.pos;
        if matches!(self.toks.get(self.pos), Some(Tok::Comma)) {
            self.pos += 1;
        }
        if self.eat_any(AVOIDING).is_some() {
            self.eat_any(GERUNDS);
            let c = self.parse_avoid_target()?;
            out.push(c);
            return Ok(true);
        }
        let by_path = self.at(&["by"]) && self.path_noun_at(1);
        if by_path || self.eat_any(PASSING).is_some() {
            self.eat(&["by"]);
            self.eat_path_noun();
            let c = if self.eat_any(BETWEEN).is_some() {
                Self::clause(Action::PassBetween, self.between_objects()?)
            } else {
                self.eat_any(PASS_NEAR_PREPS);
                Self::clause(Action::PassNear, vec![self.parse_refexpr()?])
            };
            // Before the destination the pass leads to.
            let dest = out[clause_start..]
                .iter()
                .rposition(|c| matches!(c.action, Action::GoTo | Action::GoNear | Action::StopAt));
            match dest {
                Some(i) => out.insert(clause_start + i, c),
                None => out.push(c),
            }
            return Ok(true);
        }
        self.pos = save;
        Ok(false)
    }
}

// ---------------------------------------------------------------------------------------------
// Singular forms.

/// The singular of a head noun and whether it was plural. Words that only look plural ("glass",
/// "bus", "mattress", "scissors") are left alone.
fn singularise(w: &str) -> (String, bool) {
    const SAME: &[&str] = &[
        "glass",
        "bus",
        "gas",
        "lens",
        "canvas",
        "atlas",
        "chassis",
        "series",
        "species",
        "news",
        "iris",
        "cactus",
        "virus",
        "status",
        "campus",
        "octopus",
        "walrus",
        "citrus",
        "hummus",
        "bonus",
        "abacus",
        "christmas",
        "this",
        "its",
        "yes",
        "plus",
        "dice",
    ];
    // Plural only in form; not more than one referent.
    const PLURAL_TANTUM: &[&str] = &[
        "scissors",
        "pants",
        "trousers",
        "jeans",
        "shorts",
        "pliers",
        "tongs",
        "tweezers",
        "binoculars",
        "stairs",
        "sunglasses",
        "eyeglasses",
        "headphones",
        "earphones",
        "clothes",
        "blinds",
    ];
    const IRREGULAR: &[(&str, &str)] = &[
        ("people", "person"),
        ("men", "man"),
        ("women", "woman"),
        ("children", "child"),
        ("feet", "foot"),
        ("teeth", "tooth"),
        ("mice", "mouse"),
        ("geese", "goose"),
        ("cacti", "cactus"),
        ("fungi", "fungus"),
    ];
    // Suffixes whose plural changes the stem (f -> ves).
    const VES: &[(&str, &str)] = &[
        ("shelves", "shelf"),
        ("knives", "knife"),
        ("leaves", "leaf"),
        ("wives", "wife"),
        ("lives", "life"),
        ("halves", "half"),
        ("loaves", "loaf"),
        ("wolves", "wolf"),
        ("calves", "calf"),
        ("scarves", "scarf"),
        ("thieves", "thief"),
    ];
    const IE: &[&str] = &[
        "cookie", "movie", "hoodie", "brownie", "zombie", "selfie", "smoothie", "calorie",
        "beanie", "necktie", "bootie", "magpie", "rookie", "goalie", "genie", "pixie", "birdie",
    ];
    const OES: &[&str] = &[
        "potatoes",
        "tomatoes",
        "heroes",
        "echoes",
        "mangoes",
        "volcanoes",
        "torpedoes",
        "mosquitoes",
        "dominoes",
    ];
    const CHES_S: &[&str] = &[
        "caches",
        "niches",
        "headaches",
        "moustaches",
        "mustaches",
        "avalanches",
        "cliches",
        "quiches",
    ];
    const SES_ES: &[&str] = &[
        "buses",
        "lenses",
        "canvases",
        "gases",
        "atlases",
        "irises",
        "cactuses",
        "walruses",
        "octopuses",
        "viruses",
        "bonuses",
        "campuses",
        "statuses",
    ];
    let same = (w.to_owned(), false);
    if SAME.contains(&w) || PLURAL_TANTUM.contains(&w) || w.len() <= 2 {
        return same;
    }
    if let Some((_, s)) = IRREGULAR.iter().find(|(p, _)| *p == w) {
        return ((*s).to_owned(), true);
    }
    for (p, s) in VES {
        if let Some(stem) = w.strip_suffix(p) {
            return (format!("{stem}{s}"), true);
        }
    }
    let strip = |n: usize| (w[..w.len() - n].to_owned(), true);
    const US_IS_PLURAL: &[&str] = &["menus", "emus", "gnus", "tutus", "skis", "taxis", "kiwis"];
    if !w.ends_with('s')
        || w.ends_with("ss")
        || ((w.ends_with("us") || w.ends_with("is")) && !US_IS_PLURAL.contains(&w))
    {
        return same;
    }
    if let Some(stem) = w.strip_suffix("ies") {
        if w.len() <= 4 || IE.contains(&format!("{stem}ie").as_str()) {
            return strip(1);
        }
        return (format!("{stem}y"), true);
    }
    if w.ends_with("oes") {
        return if OES.contains(&w) { strip(2) } else { strip(1) };
    }
    if w.ends_with("ches") || w.ends_with("shes") {
        return if CHES_S.contains(&w) {
            strip(1)
        } else {
            strip(2)
        };
    }
    if w.ends_with("xes") || w.ends_with("sses") || w.ends_with("zzes") {
        return strip(2);
    }
    if w.ends_with("ses") && SES_ES.contains(&w) {
        return strip(2);
    }
    strip(1)
}

#[cfg(test)]
mod tests;
