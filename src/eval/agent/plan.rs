//! What the scripted agent's parser makes of a question: its kind, its clauses in order, and the
//! referring expressions they name with their relations. `embodied-nav-mcp eval parse` prints it
//! as JSON, one line per question; the scripted agent executes it through the tools.

use serde::{Deserialize, Serialize};

use crate::eval::corpus::QuestionKind;

/// A parsed question.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Plan {
    pub kind: QuestionKind,
    /// In the order the question gives them. Object reference: one `find`; numerical: one `count`.
    pub clauses: Vec<Clause>,
}

/// One step of a question.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Clause {
    pub action: Action,
    /// The objects the clause names: one, or two for `pass_between` / `avoid_between`.
    pub objects: Vec<RefExpr>,
}

/// What a clause asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Action {
    /// "go to the X", "head to", "move to", "navigate to".
    GoTo,
    /// "go near the X", "approach".
    GoNear,
    /// "stop at / by / next to the X", "end at", "finish".
    StopAt,
    /// "take the path between A and B", "pass between", "go between".
    PassBetween,
    /// "take the path near X", "pass by X".
    PassNear,
    /// "avoid the path between A and B", "don't go between".
    AvoidBetween,
    /// "avoid the X", "avoid the path near X", "stay away from X".
    AvoidNear,
    /// Object reference: "find the X", "the X ...".
    Find,
    /// Numerical: "how many X ...", "count the number of X ...".
    Count,
}

impl Action {
    /// Whether the clause is a keep-out the whole instruction must respect.
    pub fn is_keep_out(self) -> bool {
        matches!(self, Action::AvoidBetween | Action::AvoidNear)
    }
}

/// A referring expression: a noun phrase and what singles its referent out.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefExpr {
    /// What goes to `ground`: the noun phrase without its relations, with its colour and size words
    /// ("the blue chair" for "the blue chair closest to the cup"), article dropped.
    pub phrase: String,
    /// The head noun phrase, singular ("chair", "potted plant").
    pub head: String,
    /// Colour and size words, in the order given ("blue", "large").
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub attributes: Vec<String>,
    /// Relations that single the referent out, applied in order.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub relations: Vec<Relation>,
    /// "the two tables", "chairs" in a count: more than one referent is meant.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub plural: bool,
}

/// A relation between a referent and other referring expressions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "relation", rename_all = "snake_case", deny_unknown_fields)]
pub enum Relation {
    /// "closest to / nearest (to) / next to... the Y" (centre to centre): the `nearest` tool.
    Closest { anchor: RefExpr },
    /// "farthest from / furthest from the Y": the `farthest` tool.
    Farthest { anchor: RefExpr },
    /// "between the A and the B": over the boxes, the candidate nearest the segment joining them.
    Between { a: RefExpr, b: RefExpr },
    /// "on (top of) the Y": resting on Y's top, over its footprint.
    On { anchor: RefExpr },
    /// "under / beneath / below the Y": under Y's bottom, within its footprint.
    Under { anchor: RefExpr },
    /// "above / over the Y": higher than Y's top, over its footprint.
    Above { anchor: RefExpr },
    /// "near / by / beside / next to the Y": footprints within the near distance.
    Near { anchor: RefExpr },
    /// "with a Y on it / on them", "that has a Y on it": some Y rests on the referent.
    With { object: RefExpr },
}

impl Relation {
    /// The referring expressions the relation names.
    pub fn anchors(&self) -> Vec<&RefExpr> {
        match self {
            Relation::Between { a, b } => vec![a, b],
            Relation::Closest { anchor }
            | Relation::Farthest { anchor }
            | Relation::On { anchor }
            | Relation::Under { anchor }
            | Relation::Above { anchor }
            | Relation::Near { anchor } => vec![anchor],
            Relation::With { object } => vec![object],
        }
    }
}

/// Why a question was not parsed (reported, never guessed).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize, thiserror::Error)]
#[error("{message} (at {at:?})")]
pub struct ParseError {
    pub message: String,
    /// The words where parsing stopped.
    pub at: String,
}
