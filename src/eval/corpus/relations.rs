//! The spatial relations the question generator (and the corpus tests) use, over the scene's
//! boxes, with ARCHITECTURE.md's metric definitions from `geometry/metric.rs`:
//!
//! - `closest` / `farthest`: box centre to box centre ([`object_distance`]); the winner must beat
//!   the runner-up by [`RelationParams::extreme_margin_m`], else the expression is ambiguous;
//! - `between A and B`: the referent's centre projects inside the segment joining A's and B's
//!   centres (strictly between its ends) and lies within [`RelationParams::between_lateral_m`] of it;
//! - `on Y`: the referent's bottom within [`RelationParams::support_gap_m`] of Y's top, and its
//!   centre over Y's footprint;
//! - `under Y`: the referent's top at most `support_gap_m` above Y's bottom, footprints overlapping;
//! - `above Y`: the referent's bottom at least Y's top less `support_gap_m`, footprints overlapping
//!   (what rests on Y is above it too);
//! - `near Y`: footprint gap ([`footprint_gap_m`]) at most [`RelationParams::near_m`];
//! - `with a Y on it`: some Y is `on` the referent.
//!
//! Colour words are the scene's `colour_name` (canonical spelling) or, without one, the nearest
//! colour word of its `colour`, as the simulated VLM reads them. Size words: `large` when the
//! object's volume is at least [`RelationParams::size_ratio`] times every other object of its
//! label; `small` when every other is at least that many times its own.
//!
//! A referring expression ([`Expr`]) is a head phrase (label, optional colour and size words) and
//! at most one relation to anchor phrases. [`resolve`] gives every object that satisfies the whole
//! expression; anchors of `closest`, `farthest`, `between`, `on`, `under`, `above` and `near` must
//! each name exactly one object (else the expression resolves to nothing: `None`), while `with a Y
//! on it` is existential over the Ys.

use serde::{Deserialize, Serialize};

use crate::geometry::{OrientedBox, Vec2, footprint_gap_m, footprints_overlap, object_distance};
use crate::sim::colours::{canonical_colour_word, nearest_colour_word};
use crate::sim::scene::{Scene, SceneObject};

/// Thresholds of the relations (the generator's; the corpus records only their results).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct RelationParams {
    /// "near": footprint gap at most this (m). 1.0: the design's near distance.
    pub near_m: f64,
    /// "between": the referent's centre at most this far (m) from the segment joining the
    /// anchors' centres. 0.75: ours.
    pub between_lateral_m: f64,
    /// "on" / "under" / "above": vertical slack between the touching faces (m). 0.05: ours.
    pub support_gap_m: f64,
    /// "large" / "small": volume ratio to every other object of the same label. 1.5: ours.
    pub size_ratio: f64,
    /// "closest" / "farthest": the winner's centre distance beats the runner-up's by at least this
    /// (m), so box noise cannot swap them. 0.3: ours.
    pub extreme_margin_m: f64,
}

impl Default for RelationParams {
    fn default() -> Self {
        Self {
            near_m: 1.0,
            between_lateral_m: 0.75,
            support_gap_m: 0.05,
            size_ratio: 1.5,
            extreme_margin_m: 0.3,
        }
    }
}

/// A size word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SizeWord {
    Large,
    Small,
}

impl SizeWord {
    pub fn word(self) -> &'static str {
        match self {
            SizeWord::Large => "large",
            SizeWord::Small => "small",
        }
    }
}

/// A noun phrase without relations: "large blue chair".
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Phrase {
    pub label: String,
    pub colour: Option<String>,
    pub size: Option<SizeWord>,
}

impl Phrase {
    pub fn label(label: &str) -> Self {
        Self {
            label: label.to_string(),
            colour: None,
            size: None,
        }
    }
    pub fn with_colour(mut self, colour: &str) -> Self {
        self.colour = Some(colour.to_string());
        self
    }
    pub fn with_size(mut self, size: SizeWord) -> Self {
        self.size = Some(size);
        self
    }
    /// "large blue chair" (no article).
    pub fn text(&self) -> String {
        let mut words: Vec<&str> = Vec::new();
        if let Some(s) = self.size {
            words.push(s.word());
        }
        if let Some(c) = &self.colour {
            words.push(c);
        }
        words.push(&self.label);
        words.join(" ")
    }
    /// "large blue chairs".
    pub fn plural_text(&self) -> String {
        let t = self.text();
        let (head, last) = match t.rfind(' ') {
            Some(i) => (&t[..=i], &t[i + 1..]),
            None => ("", t.as_str()),
        };
        format!("{head}{}", plural(last))
    }
}

/// A relation to anchors.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub enum Rel {
    Closest(Phrase),
    Farthest(Phrase),
    Between(Phrase, Phrase),
    On(Phrase),
    Under(Phrase),
    Above(Phrase),
    Near(Phrase),
    /// "with a Y on it".
    With(Phrase),
}

impl Rel {
    pub fn name(&self) -> &'static str {
        match self {
            Rel::Closest(_) => "closest",
            Rel::Farthest(_) => "farthest",
            Rel::Between(..) => "between",
            Rel::On(_) => "on",
            Rel::Under(_) => "under",
            Rel::Above(_) => "above",
            Rel::Near(_) => "near",
            Rel::With(_) => "with",
        }
    }
    /// "closest to the sofa", "with a cup on it".
    pub fn text(&self) -> String {
        match self {
            Rel::Closest(a) => format!("closest to the {}", a.text()),
            Rel::Farthest(a) => format!("farthest from the {}", a.text()),
            Rel::Between(a, b) => format!("between the {} and the {}", a.text(), b.text()),
            Rel::On(a) => format!("on the {}", a.text()),
            Rel::Under(a) => format!("under the {}", a.text()),
            Rel::Above(a) => format!("above the {}", a.text()),
            Rel::Near(a) => format!("near the {}", a.text()),
            Rel::With(y) => format!("with {} {} on it", article(&y.text()), y.text()),
        }
    }
}

/// A referring expression: head phrase and at most one relation.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
pub struct Expr {
    pub head: Phrase,
    pub rel: Option<Rel>,
}

impl Expr {
    pub fn plain(head: Phrase) -> Self {
        Self { head, rel: None }
    }
    pub fn with(head: Phrase, rel: Rel) -> Self {
        Self {
            head,
            rel: Some(rel),
        }
    }
    /// "blue chair closest to the sofa" (no leading article).
    pub fn text(&self) -> String {
        match &self.rel {
            None => self.head.text(),
            Some(r) => format!("{} {}", self.head.text(), r.text()),
        }
    }
}

/// "a" or "an" before a word.
pub fn article(word: &str) -> &'static str {
    match word.chars().next().map(|c| c.to_ascii_lowercase()) {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

/// English plural of one word: -s, -es after s/x/z/ch/sh, -ies after a consonant and y, -ves for
/// -f/-fe of shelf/knife words; a handful of irregulars.
pub fn plural(word: &str) -> String {
    let w = word;
    let lower = w.to_ascii_lowercase();
    for (s, p) in [("person", "people"), ("mouse", "mice"), ("foot", "feet")] {
        if lower == s {
            return p.to_string();
        }
    }
    if lower.ends_with("shelf") || lower.ends_with("leaf") {
        return format!("{}ves", &w[..w.len() - 1]);
    }
    if lower.ends_with("knife") {
        return format!("{}ves", &w[..w.len() - 2]);
    }
    let ends = |s: &str| lower.ends_with(s);
    if ends("s") || ends("x") || ends("z") || ends("ch") || ends("sh") {
        return format!("{w}es");
    }
    if ends("y") {
        let before = lower.chars().rev().nth(1);
        if !matches!(before, Some('a' | 'e' | 'i' | 'o' | 'u')) {
            return format!("{}ies", &w[..w.len() - 1]);
        }
    }
    format!("{w}s")
}

/// The object's colour word: its `colour_name` (canonical spelling), else the nearest word.
pub fn colour_word(o: &SceneObject) -> String {
    match o.colour_name.as_deref() {
        Some(n) => canonical_colour_word(n).map_or_else(|| n.to_lowercase(), str::to_owned),
        None => nearest_colour_word(o.colour).to_owned(),
    }
}

fn volume(o: &SceneObject) -> f64 {
    o.size[0] * o.size[1] * o.size[2]
}

/// Whether the size word holds for `o` among the objects of its label.
pub fn size_word_holds(scene: &Scene, o: &SceneObject, word: SizeWord, ratio: f64) -> bool {
    let others: Vec<f64> = scene
        .objects
        .iter()
        .filter(|p| p.id != o.id && p.label == o.label)
        .map(volume)
        .collect();
    if others.is_empty() {
        return false;
    }
    let v = volume(o);
    match word {
        SizeWord::Large => others.iter().all(|&u| v >= ratio * u),
        SizeWord::Small => others.iter().all(|&u| v * ratio <= u),
    }
}

/// Every object the phrase names (label, colour and size words), in scene order.
pub fn phrase_matches(scene: &Scene, p: &Phrase, params: &RelationParams) -> Vec<u32> {
    scene
        .objects
        .iter()
        .filter(|o| o.label == p.label)
        .filter(|o| p.colour.as_ref().is_none_or(|c| colour_word(o) == *c))
        .filter(|o| {
            p.size
                .is_none_or(|s| size_word_holds(scene, o, s, params.size_ratio))
        })
        .map(|o| o.id)
        .collect()
}

/// `r` rests on `a`: bottom within the gap of a's top, centre over a's footprint.
pub fn is_on(r: &OrientedBox, a: &OrientedBox, params: &RelationParams) -> bool {
    (r.z_min() - a.z_max()).abs() <= params.support_gap_m && a.contains_xy(r.centre.xy())
}

/// `r` is under `a`: its top at most the gap above a's bottom, footprints overlapping.
pub fn is_under(r: &OrientedBox, a: &OrientedBox, params: &RelationParams) -> bool {
    r.z_max() <= a.z_min() + params.support_gap_m && footprints_overlap(r, a)
}

/// `r` is above `a`: its bottom at least a's top less the gap, footprints overlapping.
pub fn is_above(r: &OrientedBox, a: &OrientedBox, params: &RelationParams) -> bool {
    r.z_min() >= a.z_max() - params.support_gap_m && footprints_overlap(r, a)
}

/// `r` is near `a`: footprint gap at most the near distance.
pub fn is_near(r: &OrientedBox, a: &OrientedBox, params: &RelationParams) -> bool {
    footprint_gap_m(r, a) <= params.near_m
}

/// `r` lies between `a` and `b`: centre projects strictly inside the centre-to-centre segment,
/// within the lateral distance of it.
pub fn is_between(
    r: &OrientedBox,
    a: &OrientedBox,
    b: &OrientedBox,
    params: &RelationParams,
) -> bool {
    let (p, pa, pb) = (r.centre.xy(), a.centre.xy(), b.centre.xy());
    let d = pb - pa;
    let len2 = d.dot(d);
    if len2 <= 1e-12 {
        return false;
    }
    let t = (p - pa).dot(d) / len2;
    if t <= 0.0 || t >= 1.0 {
        return false;
    }
    let foot: Vec2 = pa + d * t;
    foot.distance(p) <= params.between_lateral_m
}

fn bbox_of(scene: &Scene, id: u32) -> Option<OrientedBox> {
    scene.object(id).map(SceneObject::bbox)
}

/// The one object a phrase names, if exactly one.
fn unique(scene: &Scene, p: &Phrase, params: &RelationParams) -> Option<u32> {
    match phrase_matches(scene, p, params).as_slice() {
        [id] => Some(*id),
        _ => None,
    }
}

/// Every object satisfying the whole expression, in scene order; `None` when an anchor that must
/// be unique is not.
pub fn resolve(scene: &Scene, e: &Expr, params: &RelationParams) -> Option<Vec<u32>> {
    let candidates = phrase_matches(scene, &e.head, params);
    let Some(rel) = &e.rel else {
        return Some(candidates);
    };
    let boxed: Vec<(u32, OrientedBox)> = candidates
        .iter()
        .filter_map(|&id| bbox_of(scene, id).map(|b| (id, b)))
        .collect();
    let anchored = |p: &Phrase| -> Option<(u32, OrientedBox)> {
        let id = unique(scene, p, params)?;
        Some((id, bbox_of(scene, id)?))
    };
    let filter = |pred: &dyn Fn(&OrientedBox) -> bool, skip: &[u32]| -> Vec<u32> {
        boxed
            .iter()
            .filter(|(id, b)| !skip.contains(id) && pred(b))
            .map(|(id, _)| *id)
            .collect()
    };
    Some(match rel {
        Rel::Closest(a) | Rel::Farthest(a) => {
            let (aid, ab) = anchored(a)?;
            let mut d: Vec<(f64, u32)> = boxed
                .iter()
                .filter(|(id, _)| *id != aid)
                .map(|(id, b)| (object_distance(b, &ab), *id))
                .collect();
            if matches!(rel, Rel::Farthest(_)) {
                d.iter_mut().for_each(|t| t.0 = -t.0);
            }
            d.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
            match d.first() {
                None => vec![],
                Some(&(best, _)) => {
                    let mut ids: Vec<u32> = d
                        .iter()
                        .filter(|t| t.0 < best + params.extreme_margin_m)
                        .map(|t| t.1)
                        .collect();
                    ids.sort_unstable_by_key(|id| candidates.iter().position(|c| c == id));
                    ids
                }
            }
        }
        Rel::Between(a, b) => {
            let (aid, ab) = anchored(a)?;
            let (bid, bb) = anchored(b)?;
            if aid == bid {
                return None;
            }
            filter(&|r| is_between(r, &ab, &bb, params), &[aid, bid])
        }
        Rel::On(a) => {
            let (aid, ab) = anchored(a)?;
            filter(&|r| is_on(r, &ab, params), &[aid])
        }
        Rel::Under(a) => {
            let (aid, ab) = anchored(a)?;
            filter(&|r| is_under(r, &ab, params), &[aid])
        }
        Rel::Above(a) => {
            let (aid, ab) = anchored(a)?;
            filter(&|r| is_above(r, &ab, params), &[aid])
        }
        Rel::Near(a) => {
            let (aid, ab) = anchored(a)?;
            filter(&|r| is_near(r, &ab, params), &[aid])
        }
        Rel::With(y) => {
            let ys: Vec<(u32, OrientedBox)> = phrase_matches(scene, y, params)
                .into_iter()
                .filter_map(|id| bbox_of(scene, id).map(|b| (id, b)))
                .collect();
            boxed
                .iter()
                .filter(|(id, b)| ys.iter().any(|(yid, yb)| yid != id && is_on(yb, b, params)))
                .map(|(id, _)| *id)
                .collect()
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::{Rgb, Spawn};

    fn obj(id: u32, label: &str, c: [f64; 3], s: [f64; 3], rgb: Rgb) -> SceneObject {
        SceneObject {
            id,
            label: label.into(),
            centre: c,
            size: s,
            heading_rad: 0.0,
            colour: rgb,
            colour_name: None,
            attributes: Default::default(),
        }
    }

    const BLUE: Rgb = Rgb(40, 80, 200);
    const RED: Rgb = Rgb(200, 30, 30);

    /// Two tables, a cup on table 1, a book on table 2, a blue and a red chair, a rug under table 1,
    /// a sofa, a lamp hanging over table 2, a small and a large box.
    fn scene() -> Scene {
        let objects = vec![
            obj(1, "table", [0.0, 0.0, 0.4], [1.0, 1.0, 0.8], RED),
            obj(2, "table", [4.0, 0.0, 0.4], [1.0, 1.0, 0.8], RED),
            // Bottom 0.8 = table 1's top; centre over it.
            obj(3, "cup", [0.2, 0.1, 0.85], [0.1, 0.1, 0.1], BLUE),
            obj(4, "book", [4.0, 0.0, 0.82], [0.2, 0.3, 0.04], RED),
            // Chair 5 at 0.95 m gap from table 1 (x 1.45..1.95 vs 0.5); chair 6 at 1.2 m from table 2.
            obj(5, "chair", [1.7, 0.0, 0.45], [0.5, 0.5, 0.9], BLUE),
            obj(6, "chair", [4.0, 1.95, 0.45], [0.5, 0.5, 0.9], RED),
            obj(7, "rug", [0.0, 0.0, 0.01], [2.0, 2.0, 0.02], RED),
            obj(8, "sofa", [2.0, -3.0, 0.4], [2.0, 0.9, 0.8], BLUE),
            obj(9, "lamp", [4.0, 0.0, 1.9], [0.3, 0.3, 0.3], RED),
            obj(10, "box", [-2.0, 2.0, 0.1], [0.2, 0.2, 0.2], RED),
            obj(11, "box", [-2.0, 3.0, 0.2], [0.4, 0.4, 0.4], RED),
        ];
        Scene {
            name: "hand".into(),
            description: None,
            spawn: Spawn::default(),
            objects,
            structures: vec![],
            traversable: None,
        }
    }

    fn p() -> RelationParams {
        RelationParams::default()
    }

    fn r(e: Expr) -> Option<Vec<u32>> {
        resolve(&scene(), &e, &p())
    }

    fn l(s: &str) -> Phrase {
        Phrase::label(s)
    }

    #[test]
    fn closest_and_farthest_by_centre() {
        assert_eq!(
            r(Expr::with(l("chair"), Rel::Closest(l("sofa")))),
            Some(vec![5])
        );
        // From the sofa (2, -3): chair 5 at sqrt(0.09 + 9) = 3.02, chair 6 at sqrt(4 + 24.5) = 5.34.
        assert_eq!(
            r(Expr::with(l("chair"), Rel::Farthest(l("sofa")))),
            Some(vec![6])
        );
        // An ambiguous anchor resolves to nothing.
        assert_eq!(r(Expr::with(l("chair"), Rel::Closest(l("table")))), None);
        // Within the margin: both chairs are ~equally far from a point between them -> ambiguous.
        let mut s = scene();
        s.objects
            .push(obj(12, "plant", [2.85, 0.975, 0.3], [0.2, 0.2, 0.6], RED));
        let e = Expr::with(l("chair"), Rel::Closest(l("plant")));
        assert_eq!(resolve(&s, &e, &p()).unwrap().len(), 2);
    }

    #[test]
    fn on_under_above_and_with() {
        assert_eq!(
            r(Expr::with(l("cup"), Rel::On(l("table").with_colour("red")))),
            None,
            "two red tables: the anchor is ambiguous"
        );
        let mut s = scene();
        s.objects[1].colour = BLUE; // table 2 is now the blue table
        let on = |e: Expr| resolve(&s, &e, &p());
        assert_eq!(
            on(Expr::with(
                l("book"),
                Rel::On(l("table").with_colour("blue"))
            )),
            Some(vec![4])
        );
        assert_eq!(
            on(Expr::with(
                l("cup"),
                Rel::On(l("table").with_colour("blue"))
            )),
            Some(vec![])
        );
        // The rug (top 0.02) is under table 1 (bottom 0.0), within the 0.05 slack.
        assert_eq!(
            on(Expr::with(
                l("rug"),
                Rel::Under(l("table").with_colour("red"))
            )),
            Some(vec![7])
        );
        // The table under the lamp: table 2 (top 0.8 <= lamp bottom 1.75).
        assert_eq!(
            on(Expr::with(l("table"), Rel::Under(l("lamp")))),
            Some(vec![2])
        );
        assert_eq!(
            on(Expr::with(
                l("lamp"),
                Rel::Above(l("table").with_colour("blue"))
            )),
            Some(vec![9])
        );
        // The table with a cup on it: table 1; with a book: table 2.
        assert_eq!(
            on(Expr::with(l("table"), Rel::With(l("cup")))),
            Some(vec![1])
        );
        assert_eq!(
            on(Expr::with(l("table"), Rel::With(l("book")))),
            Some(vec![2])
        );
        assert_eq!(
            on(Expr::with(l("table"), Rel::With(l("sofa")))),
            Some(vec![])
        );
    }

    #[test]
    fn near_is_a_footprint_gap() {
        // Chair 5's gap to table 1 is 0.95 m (x 0.5 to 1.45): near.
        let mut s = scene();
        s.objects[1].colour = BLUE;
        let e = Expr::with(l("chair"), Rel::Near(l("table").with_colour("red")));
        assert_eq!(resolve(&s, &e, &p()), Some(vec![5]));
        // Chair 6's gap to table 2 is 1.7 - 0.5 = 1.2 m (in y): not near at 1.0, near at 1.25.
        let e = Expr::with(l("chair"), Rel::Near(l("table").with_colour("blue")));
        assert_eq!(resolve(&s, &e, &p()), Some(vec![]));
        let far = RelationParams {
            near_m: 1.25,
            ..p()
        };
        assert_eq!(resolve(&s, &e, &far), Some(vec![6]));
    }

    #[test]
    fn between_projects_inside_the_centre_segment() {
        let mut s = scene();
        s.objects[1].colour = BLUE;
        // Chair 5 at (1.7, 0): on the segment (0,0)-(4,0), t = 0.425, lateral 0; chair 6 at t = 1.
        let e = Expr::with(
            l("chair"),
            Rel::Between(
                l("table").with_colour("red"),
                l("table").with_colour("blue"),
            ),
        );
        assert_eq!(resolve(&s, &e, &p()), Some(vec![5]));
        // Moved 0.8 m off the segment: no longer between at 0.75 m lateral.
        s.objects[4].centre[1] = 0.8;
        assert_eq!(resolve(&s, &e, &p()), Some(vec![]));
        // Beyond the end (x = 4.5, t > 1): not between.
        s.objects[4].centre = [4.5, 0.0, 0.45];
        assert_eq!(resolve(&s, &e, &p()), Some(vec![]));
    }

    #[test]
    fn colour_and_size_words() {
        assert_eq!(
            r(Expr::plain(l("chair").with_colour("blue"))),
            Some(vec![5])
        );
        assert_eq!(r(Expr::plain(l("chair").with_colour("red"))), Some(vec![6]));
        // Box volumes 0.008 and 0.064: ratio 8.
        assert_eq!(
            r(Expr::plain(l("box").with_size(SizeWord::Large))),
            Some(vec![11])
        );
        assert_eq!(
            r(Expr::plain(l("box").with_size(SizeWord::Small))),
            Some(vec![10])
        );
        // Equal tables: neither large nor small; a lone sofa is never "large".
        assert_eq!(
            r(Expr::plain(l("table").with_size(SizeWord::Large))),
            Some(vec![])
        );
        assert_eq!(
            r(Expr::plain(l("sofa").with_size(SizeWord::Large))),
            Some(vec![])
        );
        let mut named = scene();
        named.objects[4].colour_name = Some("Gray".into());
        assert_eq!(colour_word(&named.objects[4]), "grey");
    }

    #[test]
    fn text_and_plurals() {
        let e = Expr::with(l("chair").with_colour("blue"), Rel::With(l("orange")));
        assert_eq!(e.text(), "blue chair with an orange on it");
        assert_eq!(plural("bookshelf"), "bookshelves");
        assert_eq!(plural("glass"), "glasses");
        assert_eq!(plural("toy"), "toys");
        assert_eq!(plural("library"), "libraries");
        assert_eq!(plural("bench"), "benches");
        assert_eq!(l("potted plant").plural_text(), "potted plants");
        assert_eq!(l("TV cabinet").plural_text(), "TV cabinets");
    }
}
