//! Exact plans for each construction of the grammar (hand-written expectations).

use super::*;

fn e(phrase: &str, head: &str) -> RefExpr {
    RefExpr {
        phrase: phrase.into(),
        head: head.into(),
        attributes: Vec::new(),
        relations: Vec::new(),
        plural: false,
    }
}

trait Build {
    fn attrs(self, a: &[&str]) -> Self;
    fn pl(self) -> Self;
    fn rel(self, r: Relation) -> Self;
}

impl Build for RefExpr {
    fn attrs(mut self, a: &[&str]) -> Self {
        self.attributes = a.iter().map(|s| (*s).to_owned()).collect();
        self
    }
    fn pl(mut self) -> Self {
        self.plural = true;
        self
    }
    fn rel(mut self, r: Relation) -> Self {
        self.relations.push(r);
        self
    }
}

fn closest(a: RefExpr) -> Relation {
    Relation::Closest { anchor: a }
}
fn farthest(a: RefExpr) -> Relation {
    Relation::Farthest { anchor: a }
}
fn between(a: RefExpr, b: RefExpr) -> Relation {
    Relation::Between { a, b }
}
fn on(a: RefExpr) -> Relation {
    Relation::On { anchor: a }
}
fn under(a: RefExpr) -> Relation {
    Relation::Under { anchor: a }
}
fn above(a: RefExpr) -> Relation {
    Relation::Above { anchor: a }
}
fn near(a: RefExpr) -> Relation {
    Relation::Near { anchor: a }
}
fn with(o: RefExpr) -> Relation {
    Relation::With { object: o }
}

fn c(action: Action, objects: Vec<RefExpr>) -> Clause {
    Clause { action, objects }
}

fn find(target: RefExpr) -> Plan {
    Plan {
        kind: QuestionKind::ObjectReference,
        clauses: vec![c(Action::Find, vec![target])],
    }
}

fn count(target: RefExpr) -> Plan {
    Plan {
        kind: QuestionKind::Numerical,
        clauses: vec![c(Action::Count, vec![target])],
    }
}

fn instr(clauses: Vec<Clause>) -> Plan {
    Plan {
        kind: QuestionKind::InstructionFollowing,
        clauses,
    }
}

fn ok(q: &str) -> Plan {
    match parse(q) {
        Ok(p) => p,
        Err(err) => panic!("{q:?} did not parse: {err}"),
    }
}

fn fails(q: &str) -> ParseError {
    match parse(q) {
        Ok(p) => panic!("{q:?} parsed as {p:?}"),
        Err(err) => err,
    }
}

// --- cmu-platform.md section 3.2, the README's examples --------------------------------------

#[test]
fn readme_numerical_example() {
    assert_eq!(
        ok("How many blue chairs are between the table and the wall?"),
        count(
            e("blue chairs", "chair")
                .attrs(&["blue"])
                .pl()
                .rel(between(e("table", "table"), e("wall", "wall")))
        )
    );
}

#[test]
fn readme_object_reference_example() {
    assert_eq!(
        ok("Find the potted plant on the kitchen island that is closest to the fridge."),
        find(
            e("potted plant", "potted plant")
                .rel(on(e("kitchen island", "kitchen island")))
                .rel(closest(e("fridge", "fridge")))
        )
    );
}

#[test]
fn readme_path_near_to_destination() {
    assert_eq!(
        ok("Take the path near the window to the fridge."),
        instr(vec![
            c(Action::PassNear, vec![e("window", "window")]),
            c(Action::GoTo, vec![e("fridge", "fridge")]),
        ])
    );
}

#[test]
fn readme_avoid_between_the_two_tables() {
    let tables = e("tables", "table").pl();
    assert_eq!(
        ok("Avoid the path between the two tables and go near the blue trash can near the window."),
        instr(vec![
            c(Action::AvoidBetween, vec![tables.clone(), tables]),
            c(
                Action::GoNear,
                vec![
                    e("blue trash can", "trash can")
                        .attrs(&["blue"])
                        .rel(near(e("window", "window")))
                ]
            ),
        ])
    );
}

// --- the generator's forms --------------------------------------------------------------------

#[test]
fn go_near_under_then_stop_at_farthest() {
    assert_eq!(
        ok("Go near the lamp under the shelf and stop at the chair farthest from the sofa"),
        instr(vec![
            c(
                Action::GoNear,
                vec![e("lamp", "lamp").rel(under(e("shelf", "shelf")))]
            ),
            c(
                Action::StopAt,
                vec![e("chair", "chair").rel(farthest(e("sofa", "sofa")))]
            ),
        ])
    );
}

#[test]
fn first_then_and_stop() {
    assert_eq!(
        ok(
            "First, go to the refrigerator, then take the path between the sofa and the coffee \
             table, and stop at the bookshelf."
        ),
        instr(vec![
            c(Action::GoTo, vec![e("refrigerator", "refrigerator")]),
            c(
                Action::PassBetween,
                vec![e("sofa", "sofa"), e("coffee table", "coffee table")]
            ),
            c(Action::StopAt, vec![e("bookshelf", "bookshelf")]),
        ])
    );
}

#[test]
fn go_to_avoiding_the_path_between() {
    assert_eq!(
        ok("Go to the bed, avoiding the path between the wardrobe and the desk."),
        instr(vec![
            c(Action::GoTo, vec![e("bed", "bed")]),
            c(
                Action::AvoidBetween,
                vec![e("wardrobe", "wardrobe"), e("desk", "desk")]
            ),
        ])
    );
}

#[test]
fn find_closest() {
    assert_eq!(
        ok("Find the office chair closest to the water cooler."),
        find(e("office chair", "office chair").rel(closest(e("water cooler", "water cooler"))))
    );
}

#[test]
fn bare_between() {
    assert_eq!(
        ok("The lamp between the bed and the wardrobe."),
        find(e("lamp", "lamp").rel(between(e("bed", "bed"), e("wardrobe", "wardrobe"))))
    );
}

#[test]
fn find_blue_on() {
    assert_eq!(
        ok("Find the blue pillow on the sofa."),
        find(
            e("blue pillow", "pillow")
                .attrs(&["blue"])
                .rel(on(e("sofa", "sofa")))
        )
    );
}

#[test]
fn how_many_on() {
    assert_eq!(
        ok("How many books are on the shelf?"),
        count(e("books", "book").pl().rel(on(e("shelf", "shelf"))))
    );
}

#[test]
fn count_with_on_them() {
    assert_eq!(
        ok("Count the number of tables with vases on them."),
        count(e("tables", "table").pl().rel(with(e("vases", "vase").pl())))
    );
}

#[test]
fn how_many_near() {
    assert_eq!(
        ok("How many chairs are near the dining table?"),
        count(
            e("chairs", "chair")
                .pl()
                .rel(near(e("dining table", "dining table")))
        )
    );
}

#[test]
fn avoid_object_and_stop() {
    assert_eq!(
        ok("Avoid the trash can and stop at the sink."),
        instr(vec![
            c(Action::AvoidNear, vec![e("trash can", "trash can")]),
            c(Action::StopAt, vec![e("sink", "sink")]),
        ])
    );
}

// --- attachment, nesting and the other relations ---------------------------------------------

#[test]
fn nested_relations_attach_to_the_outermost_referent() {
    // Documented: "closest to the lamp" singles out the pillow, not the sofa.
    assert_eq!(
        ok("The pillow on the sofa closest to the lamp."),
        find(
            e("pillow", "pillow")
                .rel(on(e("sofa", "sofa")))
                .rel(closest(e("lamp", "lamp")))
        )
    );
}

#[test]
fn next_to_is_near() {
    assert_eq!(
        ok("Find the trash can next to the desk"),
        find(e("trash can", "trash can").rel(near(e("desk", "desk"))))
    );
}

#[test]
fn above_beneath_and_that_has() {
    assert_eq!(
        ok("Locate the picture above the fireplace."),
        find(e("picture", "picture").rel(above(e("fireplace", "fireplace"))))
    );
    assert_eq!(
        ok("Where is the rug beneath the coffee table?"),
        find(e("rug", "rug").rel(under(e("coffee table", "coffee table"))))
    );
    assert_eq!(
        ok("Identify the desk that has a monitor on it."),
        find(e("desk", "desk").rel(with(e("monitor", "monitor"))))
    );
}

#[test]
fn prenominal_superlative_and_size_words() {
    assert_eq!(
        ok("Select the closest large cabinet to the TV."),
        find(
            e("large cabinet", "cabinet")
                .attrs(&["large"])
                .rel(closest(e("tv", "tv")))
        )
    );
}

#[test]
fn superlatives_with_plural_heads_and_which() {
    assert_eq!(
        ok("Which of the armchairs is farthest away from the window?"),
        find(e("armchairs", "armchair").rel(farthest(e("window", "window"))))
    );
}

#[test]
fn between_first_end_takes_its_relations() {
    assert_eq!(
        ok("Find the stool between the chair near the window and the counter."),
        find(e("stool", "stool").rel(between(
            e("chair", "chair").rel(near(e("window", "window"))),
            e("counter", "counter")
        )))
    );
}

#[test]
fn two_relations_joined_by_and() {
    assert_eq!(
        ok("Find the cup on the table and closest to the sink"),
        find(
            e("cup", "cup")
                .rel(on(e("table", "table")))
                .rel(closest(e("sink", "sink")))
        )
    );
}

// --- instruction variants ---------------------------------------------------------------------

#[test]
fn participle_pass_goes_before_its_destination() {
    assert_eq!(
        ok("Head to the door, passing between the sofa and the armchair."),
        instr(vec![
            c(
                Action::PassBetween,
                vec![e("sofa", "sofa"), e("armchair", "armchair")]
            ),
            c(Action::GoTo, vec![e("door", "door")]),
        ])
    );
}

#[test]
fn negations_and_keep_away() {
    assert_eq!(
        ok(
            "Don't go between the bed and the dresser, then stay away from the lamp; end at the door"
        ),
        instr(vec![
            c(
                Action::AvoidBetween,
                vec![e("bed", "bed"), e("dresser", "dresser")]
            ),
            c(Action::AvoidNear, vec![e("lamp", "lamp")]),
            c(Action::StopAt, vec![e("door", "door")]),
        ])
    );
}

#[test]
fn pass_forms() {
    assert_eq!(
        ok(
            "Walk past the piano, go through the space between the two plants and approach the sofa"
        ),
        instr(vec![
            c(Action::PassNear, vec![e("piano", "piano")]),
            c(
                Action::PassBetween,
                vec![e("plants", "plant").pl(), e("plants", "plant").pl()]
            ),
            c(Action::GoNear, vec![e("sofa", "sofa")]),
        ])
    );
}

#[test]
fn avoid_the_path_near_and_stop_in_front_of() {
    assert_eq!(
        ok("Avoid the path near the oven and stop in front of the microwave."),
        instr(vec![
            c(Action::AvoidNear, vec![e("oven", "oven")]),
            c(Action::StopAt, vec![e("microwave", "microwave")]),
        ])
    );
}

#[test]
fn area_rug_is_an_object_not_a_path() {
    assert_eq!(
        ok("Avoid the area rug, then go to the desk."),
        instr(vec![
            c(Action::AvoidNear, vec![e("area rug", "area rug")]),
            c(Action::GoTo, vec![e("desk", "desk")]),
        ])
    );
}

// --- words ------------------------------------------------------------------------------------

#[test]
fn singular_forms() {
    for (p, s, plural) in [
        ("chairs", "chair", true),
        ("shelves", "shelf", true),
        ("bookshelves", "bookshelf", true),
        ("boxes", "box", true),
        ("benches", "bench", true),
        ("glasses", "glass", true),
        ("glass", "glass", false),
        ("bus", "bus", false),
        ("buses", "bus", true),
        ("vases", "vase", true),
        ("stoves", "stove", true),
        ("knives", "knife", true),
        ("cookies", "cookie", true),
        ("libraries", "library", true),
        ("potatoes", "potato", true),
        ("shoes", "shoe", true),
        ("dishes", "dish", true),
        ("mattress", "mattress", false),
        ("scissors", "scissors", false),
        ("people", "person", true),
        ("cactus", "cactus", false),
        ("tvs", "tv", true),
    ] {
        assert_eq!(singularise(p), (s.to_owned(), plural), "{p}");
    }
}

#[test]
fn colours_shades_and_of_heads() {
    assert_eq!(
        ok("How many dark blue bottles of water are on the counter?"),
        count(
            e("dark blue bottles of water", "bottle of water")
                .attrs(&["dark blue"])
                .pl()
                .rel(on(e("counter", "counter")))
        )
    );
}

#[test]
fn number_words_mark_plural() {
    assert_eq!(
        ok("Find the lamp between two nightstands."),
        find(e("lamp", "lamp").rel(between(
            e("nightstands", "nightstand").pl(),
            e("nightstands", "nightstand").pl()
        )))
    );
}

// --- refusals ---------------------------------------------------------------------------------

#[test]
fn refusals_say_where() {
    let err = fails("Jump to the chair.");
    assert_eq!(err.message, "unknown verb");
    assert_eq!(err.at, "jump to the chair.");
    let err = fails("Find the chair closest to");
    assert_eq!(err.message, "expected an object");
    assert_eq!(err.at, "");
    let err = fails("Find the chair behind the sofa.");
    assert!(err.message.contains("behind"), "{err}");
    assert_eq!(err.at, "behind the sofa.");
    let err = fails("Go to the sofa and the table.");
    assert_eq!(err.at, "the table.");
    let err = fails("Find the red one near the bed.");
    assert!(err.message.contains("one"), "{err}");
    let err = fails("Go to the nearest chair.");
    assert!(err.message.contains("superlative"), "{err}");
    let err = fails("Find the second chair from the left.");
    assert!(err.message.contains("ordinal"), "{err}");
    let err = fails("Go to the sofa in the living room.");
    assert!(err.message.contains("\"in\""), "{err}");
    let err = fails("   ");
    assert_eq!(err.message, "empty question");
    let err = fails("Pass between the sofa.");
    assert!(err.message.contains("two objects"), "{err}");
    let err = fails("How many chairs are near?");
    assert_eq!(err.message, "expected an object");
    let err = fails("Go to the left chair.");
    assert!(err.message.contains("viewpoint"), "{err}");
    assert_eq!(err.at, "left chair.");
    let err = fails("Find the chair on the left of the table.");
    assert!(err.message.contains("left of"), "{err}");
    assert_eq!(err.at, "on the left of the table.");
}

#[test]
fn comparative_and_superlative_size_words_are_attributes() {
    assert_eq!(
        ok("Find the smallest plant near the window."),
        find(
            e("smallest plant", "plant")
                .attrs(&["smallest"])
                .rel(near(e("window", "window")))
        )
    );
    assert_eq!(
        ok("Go to the biggest sofa."),
        instr(vec![c(
            Action::GoTo,
            vec![e("biggest sofa", "sofa").attrs(&["biggest"])]
        )])
    );
}

#[test]
fn an_object_named_with_an_ordinal_word_is_not_an_ordinal() {
    assert_eq!(
        ok("Find the first aid kit closest to the door."),
        find(e("first aid kit", "first aid kit").rel(closest(e("door", "door"))))
    );
    assert!(fails("Find the first chair.").message.contains("ordinal"));
}

#[test]
fn parse_lines_writes_one_json_line_per_question() {
    let input = "Find the chair closest to the bed.\n\n  \nFly to the moon\nHow many cups are on the table?\n";
    let mut out = Vec::new();
    let (parsed, failed) = parse_lines(input.as_bytes(), &mut out).unwrap();
    assert_eq!((parsed, failed), (2, 1));
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    let first: Plan = serde_json::from_str(lines[0]).unwrap();
    assert_eq!(
        first,
        find(e("chair", "chair").rel(closest(e("bed", "bed"))))
    );
    let err: serde_json::Value = serde_json::from_str(lines[1]).unwrap();
    assert_eq!(err["error"], "unknown verb");
    assert_eq!(err["at"], "fly to the moon");
    assert_eq!(err["question"], "Fly to the moon");
    assert!(lines[2].contains("\"kind\":\"numerical\""), "{}", lines[2]);
}

#[test]
fn participle_modifiers_and_can() {
    assert_eq!(
        ok("How many trash cans can be found near the standing lamp?"),
        count(
            e("trash cans", "trash can")
                .pl()
                .rel(near(e("standing lamp", "standing lamp")))
        )
    );
    assert_eq!(
        ok("Find the lamp standing next to the bed."),
        find(e("lamp", "lamp").rel(near(e("bed", "bed"))))
    );
}

#[test]
fn and_then_a_verb_ends_a_plural_between() {
    let sofas = e("sofas", "sofa").pl();
    assert_eq!(
        ok("Keep away from the path between the two sofas and head to the front door."),
        instr(vec![
            c(Action::AvoidBetween, vec![sofas.clone(), sofas]),
            c(Action::GoTo, vec![e("front door", "front door")]),
        ])
    );
}

#[test]
fn stand_is_a_noun_unless_a_relation_follows() {
    assert_eq!(
        ok("Pass by the coffee table, then go to the TV stand."),
        instr(vec![
            c(Action::PassNear, vec![e("coffee table", "coffee table")]),
            c(Action::GoTo, vec![e("tv stand", "tv stand")]),
        ])
    );
    assert_eq!(
        ok("How many TV stands are there?"),
        count(e("tv stands", "tv stand").pl())
    );
    assert_eq!(
        ok("Find the vase that stands on the shelf"),
        find(e("vase", "vase").rel(on(e("shelf", "shelf"))))
    );
}
