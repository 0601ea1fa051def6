//! `eval parse` over `fixtures/questions/phrasings.txt`: sentences in the challenge's style written
//! for this test (not the generator's output), every one of which must parse; deliberately
//! malformed lines, each of which must be refused; and the plans of a dozen of them, written by
//! hand.

use embodied_nav_mcp::eval::agent::parse::{parse, parse_lines};
use embodied_nav_mcp::eval::agent::plan::{Action, Clause, Plan, RefExpr, Relation};
use embodied_nav_mcp::eval::corpus::QuestionKind;

const PHRASINGS: &str = include_str!("../../fixtures/questions/phrasings.txt");

fn e(phrase: &str, head: &str) -> RefExpr {
    RefExpr {
        phrase: phrase.into(),
        head: head.into(),
        attributes: Vec::new(),
        relations: Vec::new(),
        plural: false,
    }
}

fn attrs(mut x: RefExpr, a: &[&str]) -> RefExpr {
    x.attributes = a.iter().map(|s| (*s).to_owned()).collect();
    x
}

fn pl(mut x: RefExpr) -> RefExpr {
    x.plural = true;
    x
}

fn rel(mut x: RefExpr, r: Relation) -> RefExpr {
    x.relations.push(r);
    x
}

fn c(action: Action, objects: Vec<RefExpr>) -> Clause {
    Clause { action, objects }
}

fn plan(kind: QuestionKind, clauses: Vec<Clause>) -> Plan {
    Plan { kind, clauses }
}

#[test]
fn every_phrasing_parses() {
    let lines = PHRASINGS.lines().filter(|l| !l.trim().is_empty()).count();
    assert!(lines >= 60, "only {lines} phrasings");
    let mut out = Vec::new();
    let (parsed, failed) = parse_lines(PHRASINGS.as_bytes(), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let errors: Vec<&str> = text
        .lines()
        .filter(|l| {
            serde_json::from_str::<serde_json::Value>(l).map_or(true, |v| v.get("error").is_some())
        })
        .collect();
    assert!(errors.is_empty(), "refused:\n{}", errors.join("\n"));
    assert_eq!((parsed, failed), (lines, 0));
    // Every line is a plan that reads back, of the kind its opening says.
    for (q, json) in PHRASINGS
        .lines()
        .filter(|l| !l.trim().is_empty())
        .zip(text.lines())
    {
        let p: Plan = serde_json::from_str(json).unwrap();
        let lower = q.to_lowercase();
        let expect = if lower.starts_with("how many") || lower.starts_with("count") {
            QuestionKind::Numerical
        } else if [
            "find", "locate", "identify", "where", "show", "point", "select", "which", "the ",
            "pick",
        ]
        .iter()
        .any(|w| lower.starts_with(w))
        {
            QuestionKind::ObjectReference
        } else {
            QuestionKind::InstructionFollowing
        };
        // "What is the number of" and "Tell me how many" are counts too.
        let expect = if lower.starts_with("what is the number") || lower.starts_with("tell me how")
        {
            QuestionKind::Numerical
        } else {
            expect
        };
        assert_eq!(p.kind, expect, "{q}");
    }
}

#[test]
fn malformed_lines_are_refused() {
    let bad = [
        "Jump over the sofa.",
        "Go to the.",
        "Find the chair closest to",
        "How many chairs are near?",
        "Go to the sofa and the table.",
        "Find the cup behind the laptop.",
        "Take the path to.",
        "Pass between the sofa.",
        "Stop the chair.",
        "Find the red one on the shelf.",
        "Go to the nearest chair.",
        "Go around the table and stop at the door.",
        "Find the second lamp from the left.",
        "Go to the sofa in the living room.",
        "Find the chair closest to the table with.",
        "and then",
        "?",
    ];
    let input = bad.join("\n");
    let mut out = Vec::new();
    let (parsed, failed) = parse_lines(input.as_bytes(), &mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!((parsed, failed), (0, bad.len()), "{text}");
    for (q, line) in bad.iter().zip(text.lines()) {
        let v: serde_json::Value = serde_json::from_str(line).unwrap();
        assert!(v["error"].is_string(), "{q}: {line}");
        assert!(v["at"].is_string(), "{q}: {line}");
        assert_eq!(v["question"], *q);
    }
}

#[test]
fn spot_checks() {
    use Action::*;
    use QuestionKind::*;
    let cases: Vec<(&str, Plan)> = vec![
        (
            "Point to the laptop on the table nearest to the window.",
            plan(
                ObjectReference,
                vec![c(
                    Find,
                    vec![rel(
                        rel(
                            e("laptop", "laptop"),
                            Relation::On {
                                anchor: e("table", "table"),
                            },
                        ),
                        Relation::Closest {
                            anchor: e("window", "window"),
                        },
                    )],
                )],
            ),
        ),
        (
            "Which armchair is closest to the TV?",
            plan(
                ObjectReference,
                vec![c(
                    Find,
                    vec![rel(
                        e("armchair", "armchair"),
                        Relation::Closest {
                            anchor: e("tv", "tv"),
                        },
                    )],
                )],
            ),
        ),
        (
            "Locate the shelf with a potted plant on top.",
            plan(
                ObjectReference,
                vec![c(
                    Find,
                    vec![rel(
                        e("shelf", "shelf"),
                        Relation::With {
                            object: e("potted plant", "potted plant"),
                        },
                    )],
                )],
            ),
        ),
        (
            "The black office chair farthest away from the printer.",
            plan(
                ObjectReference,
                vec![c(
                    Find,
                    vec![rel(
                        attrs(e("black office chair", "office chair"), &["black"]),
                        Relation::Farthest {
                            anchor: e("printer", "printer"),
                        },
                    )],
                )],
            ),
        ),
        (
            "How many boxes are under the bed?",
            plan(
                Numerical,
                vec![c(
                    Count,
                    vec![rel(
                        pl(e("boxes", "box")),
                        Relation::Under {
                            anchor: e("bed", "bed"),
                        },
                    )],
                )],
            ),
        ),
        (
            "How many chairs can be found around the table?",
            plan(
                Numerical,
                vec![c(
                    Count,
                    vec![rel(
                        pl(e("chairs", "chair")),
                        Relation::Near {
                            anchor: e("table", "table"),
                        },
                    )],
                )],
            ),
        ),
        (
            "Count the number of shelves with books on them.",
            plan(
                Numerical,
                vec![c(
                    Count,
                    vec![rel(
                        pl(e("shelves", "shelf")),
                        Relation::With {
                            object: pl(e("books", "book")),
                        },
                    )],
                )],
            ),
        ),
        (
            "Move to the desk, then go near the printer, and finally stop by the window.",
            plan(
                InstructionFollowing,
                vec![
                    c(GoTo, vec![e("desk", "desk")]),
                    c(GoNear, vec![e("printer", "printer")]),
                    c(StopAt, vec![e("window", "window")]),
                ],
            ),
        ),
        (
            "Navigate to the toilet without passing between the sink and the bathtub.",
            plan(
                InstructionFollowing,
                vec![
                    c(GoTo, vec![e("toilet", "toilet")]),
                    c(
                        AvoidBetween,
                        vec![e("sink", "sink"), e("bathtub", "bathtub")],
                    ),
                ],
            ),
        ),
        (
            "Go to the fridge by the path near the window.",
            plan(
                InstructionFollowing,
                vec![
                    c(PassNear, vec![e("window", "window")]),
                    c(GoTo, vec![e("fridge", "fridge")]),
                ],
            ),
        ),
        (
            "Head over to the bookshelf, then pass the red armchair on the way to the door.",
            plan(
                InstructionFollowing,
                vec![
                    c(GoTo, vec![e("bookshelf", "bookshelf")]),
                    c(
                        PassNear,
                        vec![attrs(e("red armchair", "armchair"), &["red"])],
                    ),
                    c(GoTo, vec![e("door", "door")]),
                ],
            ),
        ),
        (
            "Keep away from the path between the two sofas and head to the piano.",
            plan(
                InstructionFollowing,
                vec![
                    c(
                        AvoidBetween,
                        vec![pl(e("sofas", "sofa")), pl(e("sofas", "sofa"))],
                    ),
                    c(GoTo, vec![e("piano", "piano")]),
                ],
            ),
        ),
        (
            "Move towards the standing lamp and stop beside the chest of drawers.",
            plan(
                InstructionFollowing,
                vec![
                    c(GoNear, vec![e("standing lamp", "standing lamp")]),
                    c(StopAt, vec![e("chest of drawers", "chest of drawers")]),
                ],
            ),
        ),
    ];
    for (q, expect) in cases {
        assert!(
            PHRASINGS.lines().any(|l| l == q),
            "{q} is not in phrasings.txt"
        );
        match parse(q) {
            Ok(p) => assert_eq!(p, expect, "{q}"),
            Err(err) => panic!("{q}: {err}"),
        }
    }
}

/// `EVAL_PARSE_FILE=questions.txt cargo test --test it eval_parse::file_from_env -- --nocapture`:
/// the grammar over any file of questions, one a line (a generated corpus's, say); every line
/// must parse. Without the variable the test has nothing to do.
#[test]
fn file_from_env() {
    let Ok(path) = std::env::var("EVAL_PARSE_FILE") else {
        return;
    };
    let text = std::fs::read_to_string(&path).unwrap();
    let mut out = Vec::new();
    let (parsed, failed) = parse_lines(text.as_bytes(), &mut out).unwrap();
    let out = String::from_utf8(out).unwrap();
    for l in out.lines().filter(|l| l.contains("\"error\"")) {
        eprintln!("{l}");
    }
    eprintln!("{path}: {parsed} parsed, {failed} refused");
    assert_eq!(failed, 0);
}

/// Every question of the committed corpora (the generator's every form) parses, to a plan of the
/// question's own kind, whose clauses name as many objects as the truth's constraints need.
#[test]
fn every_corpus_question_parses_to_its_kind() {
    use embodied_nav_mcp::eval::corpus::{Truth, load_corpus};
    let root = env!("CARGO_MANIFEST_DIR");
    let mut n = 0;
    for dir in ["fixtures/corpus", "fixtures/corpus-smoke"] {
        for scene in load_corpus(&std::path::Path::new(root).join(dir)).unwrap() {
            for q in &scene.corpus.questions {
                let plan = parse(&q.text).unwrap_or_else(|e| panic!("{}: {:?}: {e}", q.id, q.text));
                assert_eq!(plan.kind, q.truth.kind(), "{}: {:?}", q.id, q.text);
                if let Truth::InstructionFollowing { constraints, .. } = &q.truth {
                    assert_eq!(
                        plan.clauses.len(),
                        constraints.len(),
                        "{}: {plan:?}",
                        q.text
                    );
                    for (c, k) in plan.clauses.iter().zip(constraints) {
                        assert_eq!(c.objects.len(), k.objects().len(), "{}: {c:?}", q.text);
                    }
                }
                n += 1;
            }
        }
    }
    assert!(n >= 83, "{n} questions");
}
