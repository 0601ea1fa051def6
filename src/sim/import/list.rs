//! The importer's input, whatever file it came from: one [`ListBox`] per line of an
//! `object_list.txt` (or row of a VLA-3D CSV), the [`Role`] its label gives it, and the
//! [`ImportError`]s and [`ImportWarning`]s that name the line. Parsing `object_list.txt` lines lives
//! here too ([`parse_line`]).

use std::f64::consts::{FRAC_PI_2, PI};
use std::fmt;

use crate::geometry::Vec2;
/// Lower case, `_` as a space, runs of white space as one space: "Door_Frame " -> "door frame".
pub use crate::sim::levels::normalise_label as normalised;

/// A zero size in a list (flat posters, decals, a degenerate scan box) becomes this, since scenes
/// require positive sizes (ours: thinner than any obstacle test cares about, still drawable).
pub const MIN_SIZE_M: f64 = 0.01;

/// A coordinate or size beyond this (in metres) is an error (ours: 10 km, far beyond any building;
/// grids over such a scene would overflow their cell arithmetic).
pub const MAX_COORDINATE_M: f64 = 1.0e4;

/// Why an `object_list.txt`, a VLA-3D CSV or an attribute file could not be imported. The caller
/// adds the file name ([`SceneError::Import`](crate::sim::scene_io::SceneError::Import)).
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("line {line}: {message}")]
    List { line: usize, message: String },
    #[error("attribute file line {line}: {message}")]
    Attributes { line: usize, message: String },
}

/// Something in the input the importer tolerated, and what it made of it: `line` is the 1-based line
/// of the input file (of the object list, or the CSV when importing one directly).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImportWarning {
    pub line: usize,
    pub message: String,
}

impl fmt::Display for ImportWarning {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

/// Collects warnings and logs each one (`tracing` warn) as it is made.
#[derive(Debug, Default)]
pub struct Warnings(pub Vec<ImportWarning>);

impl Warnings {
    pub fn push(&mut self, line: usize, message: String) {
        tracing::warn!("line {line}: {message}");
        self.0.push(ImportWarning { line, message });
    }
}

/// One box of the input.
#[derive(Debug, Clone)]
pub struct ListBox {
    pub line: usize,
    pub id: u32,
    /// The label as written (trimmed); roles are decided on [`normalised`] text.
    pub label: String,
    pub centre: [f64; 3],
    pub size: [f64; 3],
    pub heading_rad: f64,
}

impl ListBox {
    /// (direction of the longer horizontal edge, its length, the shorter edge's length).
    pub fn long_axis(&self) -> (f64, f64, f64) {
        if self.size[0] >= self.size[1] {
            (self.heading_rad, self.size[0], self.size[1])
        } else {
            (self.heading_rad + FRAC_PI_2, self.size[1], self.size[0])
        }
    }
    pub fn z_min(&self) -> f64 {
        self.centre[2] - self.size[2] / 2.0
    }
    pub fn z_max(&self) -> f64 {
        self.centre[2] + self.size[2] / 2.0
    }
    pub fn xy(&self) -> Vec2 {
        Vec2::new(self.centre[0], self.centre[1])
    }
    /// The four footprint corners.
    pub fn corners(&self) -> [Vec2; 4] {
        let (hl, hw) = (self.size[0] / 2.0, self.size[1] / 2.0);
        [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
            .map(|(sx, sy)| self.xy() + Vec2::new(sx * hl, sy * hw).rotated(self.heading_rad))
    }
    /// Whether `p` lies in the footprint grown by `margin_m`.
    pub fn footprint_contains(&self, p: Vec2, margin_m: f64) -> bool {
        let d = (p - self.xy()).rotated(-self.heading_rad);
        d.x.abs() <= self.size[0] / 2.0 + margin_m && d.y.abs() <= self.size[1] / 2.0 + margin_m
    }
}

/// Angle between two undirected axes, in [0, pi/2].
pub fn axis_diff_rad(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// What a label makes of a box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Floor,
    Ceiling,
    Wall,
    DoorFrame,
    Door,
    /// A doorway named as such: an opening in the wall it stands in, no leaf.
    Doorway,
    /// An annotation artefact (`remove`, `delete`): dropped with a warning.
    Artefact,
    Object,
}

/// Labels that mark a box as an annotation artefact rather than a thing (VLA-3D and HM3D tools use
/// `remove` for a box an annotator struck out).
pub const ARTEFACT_LABELS: &[&str] = &["remove", "removed", "delete", "deleted", "void"];

/// Labels that say "something, class unknown": kept as anonymous obstacles (they block the robot and
/// the lidar sees them) that no question can usefully name.
pub const ANONYMOUS_LABELS: &[&str] = &[
    "object",
    "objects",
    "unknown",
    "otherprop",
    "other prop",
    "otherstructure",
    "otherfurniture",
    "misc",
    "stuff",
];

pub fn role_of(label: &str) -> Role {
    let l = normalised(label);
    match l.as_str() {
        "floor" | "ground" => Role::Floor,
        "ceiling" => Role::Ceiling,
        "wall" | "walls" => Role::Wall,
        "door frame" | "doorframe" | "door frames" | "door jamb" => Role::DoorFrame,
        "door" | "doors" => Role::Door,
        "doorway" | "door way" | "opening" | "passage" => Role::Doorway,
        _ if ARTEFACT_LABELS.contains(&l.as_str()) => Role::Artefact,
        // "brick wall" is a wall; "wall lamp" is not.
        _ if l.ends_with(" wall") => Role::Wall,
        // "garage door frame", "shower door frame".
        _ if l.ends_with(" door frame") || l.ends_with(" doorframe") => Role::DoorFrame,
        _ if l.ends_with(" door") => Role::Door,
        _ => Role::Object,
    }
}

/// Whether a label is one of [`ANONYMOUS_LABELS`].
pub fn is_anonymous(label: &str) -> bool {
    ANONYMOUS_LABELS.contains(&normalised(label).as_str())
}

pub const FIELD_NAMES: [&str; 7] = ["x", "y", "z", "length", "width", "height", "heading"];

/// Check a box's centre and sizes: beyond [`MAX_COORDINATE_M`] or a negative size is an error, a
/// zero size becomes [`MIN_SIZE_M`] with a warning.
pub fn fix_sizes(
    line: usize,
    label: &str,
    centre: &[f64; 3],
    size: &mut [f64; 3],
    warnings: &mut Warnings,
) -> Result<(), ImportError> {
    for (k, v) in centre.iter().chain(size.iter()).enumerate() {
        if v.abs() > MAX_COORDINATE_M {
            let name = ["x", "y", "z", "length", "width", "height"][k];
            return Err(ImportError::List {
                line,
                message: format!(
                    "{name} {v:e} is beyond {MAX_COORDINATE_M} m: not a box of a building"
                ),
            });
        }
    }
    let mut zero = Vec::new();
    for (k, s) in size.iter_mut().enumerate() {
        if *s < 0.0 {
            return Err(ImportError::List {
                line,
                message: format!("{} {} is negative", FIELD_NAMES[3 + k], *s),
            });
        }
        if *s == 0.0 {
            zero.push(FIELD_NAMES[3 + k]);
            *s = MIN_SIZE_M;
        }
    }
    if !zero.is_empty() {
        warnings.push(
            line,
            format!(
                "`{label}` has zero {}: using {MIN_SIZE_M} m",
                zero.join(" and ")
            ),
        );
    }
    Ok(())
}

/// One line of `object_list.txt`: `None` for blank lines and `#` comments.
pub fn parse_line(
    line_no: usize,
    raw: &str,
    warnings: &mut Warnings,
) -> Result<Option<ListBox>, ImportError> {
    let err = |message: String| ImportError::List {
        line: line_no,
        message,
    };
    let line = raw.trim().trim_start_matches('\u{feff}');
    if line.is_empty() || line.starts_with('#') {
        return Ok(None);
    }
    let mut rest = line;
    let mut tokens = Vec::with_capacity(8);
    for k in 0..8 {
        rest = rest.trim_start();
        let end = rest.find(char::is_whitespace).unwrap_or(rest.len());
        if end == 0 {
            return Err(err(format!(
                "expected 9 fields `id x y z length width height heading \"label\"`, found {k}"
            )));
        }
        tokens.push(&rest[..end]);
        rest = &rest[end..];
    }
    let id: u32 = tokens[0]
        .parse()
        .map_err(|_| err(format!("id `{}` is not a non-negative integer", tokens[0])))?;
    let mut v = [0.0; 7];
    for (k, tok) in tokens[1..].iter().enumerate() {
        let x: f64 = tok
            .parse()
            .map_err(|_| err(format!("{} `{tok}` is not a number", FIELD_NAMES[k])))?;
        if !x.is_finite() {
            return Err(err(format!("{} `{tok}` is not finite", FIELD_NAMES[k])));
        }
        v[k] = x;
    }
    let rest = rest.trim();
    let label = if let Some(quoted) = rest.strip_prefix('"') {
        let close = quoted
            .rfind('"')
            .ok_or_else(|| err(format!("label {rest} has no closing quote")))?;
        if !quoted[close + 1..].trim().is_empty() {
            return Err(err(format!(
                "unexpected text `{}` after the quoted label",
                quoted[close + 1..].trim()
            )));
        }
        quoted[..close].trim().to_string()
    } else {
        // Some exports leave single-word labels unquoted.
        rest.to_string()
    };
    if label.is_empty() {
        return Err(err("empty label".into()));
    }
    let mut size = [v[3], v[4], v[5]];
    fix_sizes(line_no, &label, &[v[0], v[1], v[2]], &mut size, warnings)?;
    Ok(Some(ListBox {
        line: line_no,
        id,
        label,
        centre: [v[0], v[1], v[2]],
        size,
        heading_rad: v[6],
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roles_on_normalised_labels() {
        assert_eq!(role_of("Door_Frame"), Role::DoorFrame);
        assert_eq!(role_of("garage door frame"), Role::DoorFrame);
        assert_eq!(role_of("  Garage   Door "), Role::Door);
        assert_eq!(role_of("Brick Wall"), Role::Wall);
        assert_eq!(role_of("wall lamp"), Role::Object);
        assert_eq!(role_of("REMOVE"), Role::Artefact);
        assert_eq!(role_of("doorway"), Role::Doorway);
        assert!(is_anonymous("Unknown"));
        assert!(!is_anonymous("unknown lamp"));
    }

    #[test]
    fn zero_sizes_warn_negative_sizes_fail() {
        let mut w = Warnings::default();
        let b = parse_line(4, "1 0 0 0 0 0.5 1 0 \"poster\"", &mut w)
            .unwrap()
            .unwrap();
        assert_eq!(b.size, [MIN_SIZE_M, 0.5, 1.0]);
        assert_eq!(w.0.len(), 1);
        assert_eq!(w.0[0].line, 4);
        assert!(w.0[0].message.contains("zero length"), "{}", w.0[0]);
        let e = parse_line(5, "1 0 0 0 -1 0.5 1 0 \"x\"", &mut w).unwrap_err();
        assert_eq!(e.to_string(), "line 5: length -1 is negative");
    }
}
