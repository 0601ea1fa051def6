//! The importer for the challenge's `object_list.txt` (`id x y z length width height heading
//! "label"`, map frame, metres, z the box centre, heading the yaw of the length edge), with an
//! optional VLA-3D attribute file (`<scene>_object_result.csv`) for colours. It turns a flat list of
//! boxes into a drivable [`Scene`]:
//!
//! - `floor` becomes a Floor structure, `ceiling` a Ceiling structure; carpets and other boxes whose top
//!   is under [`FLOOR_TOP_MAX_M`](super::scene::FLOOR_TOP_MAX_M) stay objects (a question may name
//!   them; the obstacle rules in `scene.rs` drive over them);
//! - walls become Wall structures; a `door frame` standing in a wall cuts an opening through it (the
//!   wall split into pieces either side, plus a header piece above the frame), keeping two Jamb
//!   structures at the frame's ends and a Lintel from the opening top to the frame top;
//! - a `door` whose long horizontal axis lies within [`CLOSED_DOOR_MAX_AXIS_DIFF_RAD`] of its
//!   frame's is closed (a Door structure filling the opening); otherwise it is open (a Door structure
//!   where it stands) and the opening is passable. Axes are compared, never raw headings: real lists
//!   give a closed door a heading 90 degrees off its frame's, with length and width swapped;
//! - things hung on a wall face (thinner than [`WALL_MOUNT_MAX_DEPTH_M`], within
//!   [`WALL_MOUNT_MAX_GAP_M`] of a wall, bottom above [`WALL_MOUNT_MIN_BOTTOM_M`]: light switches,
//!   mirrors, windows) get the attribute `mounting: wall` and are no obstacles; paintings and wall
//!   lamps above 1.25 m are no obstacles anyway; all stay objects so questions can name them;
//! - a list with no walls gets four perimeter walls from its floor box, marked `synthesised`.
//!
//! ```
//! use embodied_nav_mcp::sim::import::import_object_list;
//! let scene = import_object_list("0 1 0 0.45 0.5 0.5 0.9 0 \"office chair\"\n", None, "one")?;
//! assert_eq!(scene.objects[0].label, "office chair");
//! assert_eq!(scene.structures.len(), 4); // synthesised perimeter walls
//! # Ok::<(), embodied_nav_mcp::sim::import::ImportError>(())
//! ```

use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;

use super::colours::{canonical_colour_word, colour_of_word};
use super::scene::{
    MOUNTING_KEY, MOUNTING_WALL, Rgb, Scene, SceneObject, Spawn, Structure, StructureKind,
    footprint_gap_m,
};
use crate::geometry::Vec2;

/// A door is closed when its long horizontal axis is within this angle of its frame's (15 degrees).
pub const CLOSED_DOOR_MAX_AXIS_DIFF_RAD: f64 = 15.0 * PI / 180.0;
/// A door frame stands in a wall when their long axes agree within this angle.
pub const FRAME_WALL_MAX_AXIS_DIFF_RAD: f64 = 15.0 * PI / 180.0;
/// ... and the frame's centre is at most this far outside the wall's footprint (list jitter).
pub const FRAME_IN_WALL_MAX_OFFSET_M: f64 = 0.15;
/// A door belongs to the nearest frame whose centre is at most this far from its own: an open
/// door swung 90 degrees has its centre about 0.7 door widths from the frame's.
pub const DOOR_TO_FRAME_MAX_DIST_M: f64 = 1.2;
/// Thickness of a jamb along the wall; the opening is the frame length less two jambs.
pub const JAMB_THICKNESS_M: f64 = 0.05;
/// Without a door, the opening's height is the frame's height less this (the lintel).
pub const LINTEL_DEFAULT_HEIGHT_M: f64 = 0.1;
/// Synthesised perimeter walls: thickness, and height when there is no ceiling box.
pub const PERIMETER_WALL_THICKNESS_M: f64 = 0.15;
pub const DEFAULT_WALL_HEIGHT_M: f64 = 2.7;
/// Without a floor box, perimeter walls enclose the objects' footprints grown by this.
pub const NO_FLOOR_MARGIN_M: f64 = 0.5;
/// A zero size in a list (flat posters, decals) becomes this, since scenes require positive sizes.
pub const MIN_SIZE_M: f64 = 0.01;
/// Wall-mounted: at most this thick across the wall ...
pub const WALL_MOUNT_MAX_DEPTH_M: f64 = 0.1;
/// ... at most this far from a wall's footprint ...
pub const WALL_MOUNT_MAX_GAP_M: f64 = 0.05;
/// ... and hung this high or higher (a skirting radiator is an obstacle).
pub const WALL_MOUNT_MIN_BOTTOM_M: f64 = 0.5;
/// Wall pieces shorter than this left over by a cut are dropped.
const MIN_PIECE_M: f64 = 0.01;

/// Why an `object_list.txt` or its attribute file could not be imported. The caller adds the file
/// name ([`SceneError::Import`](super::scene_io::SceneError::Import)).
#[derive(Debug, thiserror::Error)]
pub enum ImportError {
    #[error("line {line}: {message}")]
    List { line: usize, message: String },
    #[error("attribute file line {line}: {message}")]
    Attributes { line: usize, message: String },
}

/// Arguments of `sim import`.
#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// The challenge's object_list.txt.
    pub object_list: PathBuf,
    /// Where to write the scene JSON.
    #[arg(long)]
    pub out: PathBuf,
    /// VLA-3D attribute CSV (`<scene>_object_result.csv`) for object colours.
    #[arg(long)]
    pub attributes: Option<PathBuf>,
    /// Scene name (defaults to the list's file stem).
    #[arg(long)]
    pub name: Option<String>,
}

/// One parsed line of `object_list.txt`.
#[derive(Debug, Clone)]
struct ListBox {
    line: usize,
    id: u32,
    label: String,
    centre: [f64; 3],
    size: [f64; 3],
    heading_rad: f64,
}

impl ListBox {
    /// (direction of the longer horizontal edge, its length, the shorter edge's length).
    fn long_axis(&self) -> (f64, f64, f64) {
        if self.size[0] >= self.size[1] {
            (self.heading_rad, self.size[0], self.size[1])
        } else {
            (self.heading_rad + FRAC_PI_2, self.size[1], self.size[0])
        }
    }
    fn z_min(&self) -> f64 {
        self.centre[2] - self.size[2] / 2.0
    }
    fn z_max(&self) -> f64 {
        self.centre[2] + self.size[2] / 2.0
    }
    fn xy(&self) -> Vec2 {
        Vec2::new(self.centre[0], self.centre[1])
    }
}

/// Angle between two undirected axes, in [0, pi/2].
fn axis_diff_rad(a: f64, b: f64) -> f64 {
    let d = (a - b).rem_euclid(PI);
    d.min(PI - d)
}

/// What a label makes of a box.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Floor,
    Ceiling,
    Wall,
    DoorFrame,
    Door,
    Object,
}

fn normalised(label: &str) -> String {
    label
        .replace('_', " ")
        .split_whitespace()
        .collect::<Vec<_>>()
        .join(" ")
        .to_lowercase()
}

fn role_of(label: &str) -> Role {
    let l = normalised(label);
    match l.as_str() {
        "floor" | "ground" => Role::Floor,
        "ceiling" => Role::Ceiling,
        "wall" | "walls" => Role::Wall,
        "door frame" | "doorframe" | "door frames" => Role::DoorFrame,
        "door" | "doors" => Role::Door,
        // "brick wall" is a wall; "wall lamp" is not.
        _ if l.ends_with(" wall") => Role::Wall,
        _ if l.ends_with(" door") => Role::Door,
        _ => Role::Object,
    }
}

const FIELD_NAMES: [&str; 7] = ["x", "y", "z", "length", "width", "height", "heading"];

fn parse_line(line_no: usize, raw: &str) -> Result<Option<ListBox>, ImportError> {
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
    for (k, s) in size.iter_mut().enumerate() {
        if *s < 0.0 {
            return Err(err(format!("{} {} is negative", FIELD_NAMES[3 + k], *s)));
        }
        if *s == 0.0 {
            tracing::warn!(line = line_no, %label, "zero {} in object list, using {MIN_SIZE_M} m", FIELD_NAMES[3 + k]);
            *s = MIN_SIZE_M;
        }
    }
    Ok(Some(ListBox {
        line: line_no,
        id,
        label,
        centre: [v[0], v[1], v[2]],
        size,
        heading_rad: v[6],
    }))
}

/// Colour facts of one object from the attribute file.
#[derive(Debug, Clone, Default, PartialEq)]
struct ColourAttr {
    rgb: Option<Rgb>,
    word: Option<String>,
}

/// Split one CSV record (double quotes, `""` escapes).
fn csv_fields(line: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut quoted = false;
    let mut chars = line.chars().peekable();
    while let Some(c) = chars.next() {
        match (c, quoted) {
            ('"', true) if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            ('"', _) => quoted = !quoted,
            (',', false) => out.push(std::mem::take(&mut cur)),
            _ => cur.push(c),
        }
    }
    out.push(cur);
    out.into_iter().map(|f| f.trim().to_string()).collect()
}

/// Parse a VLA-3D `<scene>_object_result.csv`: columns found by name in any order; `_` or an empty
/// cell means no value; other columns ignored; bad numbers are errors.
fn parse_attributes(text: &str) -> Result<HashMap<u32, ColourAttr>, ImportError> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim_start_matches('\u{feff}')))
        .filter(|(_, l)| !l.trim().is_empty());
    let (header_line, header) = lines.next().ok_or(ImportError::Attributes {
        line: 1,
        message: "empty file (expected a header with `object_id`)".into(),
    })?;
    let columns: Vec<String> = csv_fields(header)
        .into_iter()
        .map(|c| c.to_lowercase())
        .collect();
    let find = |name: &str| columns.iter().position(|c| c == name);
    let id_col = find("object_id").ok_or_else(|| ImportError::Attributes {
        line: header_line,
        message: format!("no `object_id` column in header ({})", columns.join(", ")),
    })?;
    let rgb_cols = [
        find("object_color_r1"),
        find("object_color_g1"),
        find("object_color_b1"),
    ];
    let word_col = find("object_color_scheme1");
    if rgb_cols.iter().all(Option::is_none) && word_col.is_none() {
        return Err(ImportError::Attributes {
            line: header_line,
            message: "no colour columns (object_color_r1/g1/b1, object_color_scheme1)".into(),
        });
    }
    let mut out = HashMap::new();
    for (line, record) in lines {
        let fields = csv_fields(record);
        let cell = |col: Option<usize>| -> Option<&str> {
            col.and_then(|c| fields.get(c))
                .map(String::as_str)
                .filter(|v| !v.is_empty() && *v != "_")
        };
        let err = |message: String| ImportError::Attributes { line, message };
        let id_text = cell(Some(id_col)).ok_or_else(|| err("missing object_id".into()))?;
        // Exports write ids as integers, some as "12.0".
        let id = id_text
            .parse::<u32>()
            .ok()
            .or_else(|| {
                id_text
                    .parse::<f64>()
                    .ok()
                    .filter(|x| x.fract() == 0.0 && *x >= 0.0 && *x <= u32::MAX as f64)
                    .map(|x| x as u32)
            })
            .ok_or_else(|| {
                err(format!(
                    "object_id `{id_text}` is not a non-negative integer"
                ))
            })?;
        let mut channels = [None; 3];
        for (k, col) in rgb_cols.iter().enumerate() {
            if let Some(t) = cell(*col) {
                let x: f64 = t.parse().map_err(|_| {
                    err(format!(
                        "{} `{t}` is not a number",
                        ["object_color_r1", "object_color_g1", "object_color_b1"][k]
                    ))
                })?;
                if !(0.0..=255.0).contains(&x) {
                    return Err(err(format!(
                        "{} {x} is outside 0..255",
                        ["object_color_r1", "object_color_g1", "object_color_b1"][k]
                    )));
                }
                channels[k] = Some(x.round() as u8);
            }
        }
        let rgb = match channels {
            [Some(r), Some(g), Some(b)] => Some(Rgb(r, g, b)),
            [None, None, None] => None,
            _ => return Err(err("colour has some of r1/g1/b1 but not all three".into())),
        };
        let word = cell(word_col).map(|w| {
            canonical_colour_word(w)
                .map(str::to_string)
                .unwrap_or_else(|| w.to_lowercase())
        });
        out.insert(id, ColourAttr { rgb, word });
    }
    Ok(out)
}

/// Default colours of common classes for lists without an attribute file, first match wins
/// (substring of the lower-case label), then [`GENERIC_COLOUR`].
pub const CLASS_COLOURS: &[(&str, Rgb)] = &[
    ("armchair", Rgb(150, 60, 50)),
    ("sofa", Rgb(90, 100, 120)),
    ("couch", Rgb(90, 100, 120)),
    ("pillow", Rgb(225, 205, 160)),
    ("cushion", Rgb(225, 205, 160)),
    ("office chair", Rgb(30, 30, 30)),
    ("chair", Rgb(130, 85, 50)),
    ("stool", Rgb(130, 85, 50)),
    ("coffee table", Rgb(110, 70, 40)),
    ("table", Rgb(150, 105, 65)),
    ("desk", Rgb(170, 130, 90)),
    ("bed", Rgb(235, 235, 230)),
    ("blanket", Rgb(60, 90, 160)),
    ("nightstand", Rgb(120, 80, 45)),
    ("wardrobe", Rgb(200, 180, 150)),
    ("cabinet", Rgb(120, 80, 45)),
    ("shelf", Rgb(140, 95, 55)),
    ("rack", Rgb(100, 100, 100)),
    ("plant", Rgb(50, 140, 60)),
    ("lamp", Rgb(240, 220, 150)),
    ("tv", Rgb(20, 20, 20)),
    ("monitor", Rgb(20, 20, 20)),
    ("laptop", Rgb(150, 150, 155)),
    ("remote", Rgb(30, 30, 30)),
    ("carpet", Rgb(170, 40, 40)),
    ("rug", Rgb(170, 40, 40)),
    ("painting", Rgb(200, 150, 60)),
    ("picture", Rgb(200, 150, 60)),
    ("mirror", Rgb(200, 210, 215)),
    ("window", Rgb(180, 210, 230)),
    ("vase", Rgb(40, 90, 170)),
    ("cup", Rgb(240, 240, 240)),
    ("mug", Rgb(240, 240, 240)),
    ("bowl", Rgb(230, 230, 225)),
    ("book", Rgb(160, 40, 40)),
    ("clock", Rgb(30, 30, 30)),
    ("switch", Rgb(240, 240, 240)),
    ("refrigerator", Rgb(225, 225, 225)),
    ("fridge", Rgb(225, 225, 225)),
    ("sink", Rgb(220, 220, 220)),
    ("toilet", Rgb(245, 245, 245)),
    ("boot", Rgb(80, 50, 30)),
    ("shoe", Rgb(80, 50, 30)),
    ("trash", Rgb(90, 90, 90)),
    ("bin", Rgb(90, 90, 90)),
];

/// The colour used for a class with no entry in [`CLASS_COLOURS`].
pub const GENERIC_COLOUR: Rgb = Rgb(160, 160, 160);

/// Default colour of a class label.
pub fn default_class_colour(label: &str) -> Rgb {
    let l = normalised(label);
    CLASS_COLOURS
        .iter()
        .find(|(k, _)| l.contains(k))
        .map(|(_, c)| *c)
        .unwrap_or(GENERIC_COLOUR)
}

fn structure(
    kind: StructureKind,
    centre: Vec2,
    z_min: f64,
    z_max: f64,
    len: f64,
    depth: f64,
    yaw: f64,
) -> Structure {
    Structure {
        kind,
        centre: [centre.x, centre.y, (z_min + z_max) / 2.0],
        size: [len, depth, z_max - z_min],
        heading_rad: yaw,
        synthesised: false,
    }
}

/// A wall from the list, with the openings cut into it (intervals along its long axis).
struct WallCut {
    centre: Vec2,
    axis_rad: f64,
    half_len_m: f64,
    thickness_m: f64,
    z_min: f64,
    z_max: f64,
    /// (start, end) along the axis from the centre, and the top of the frame that made the cut.
    cuts: Vec<(f64, f64, f64)>,
}

impl WallCut {
    fn from_box(b: &ListBox) -> Self {
        let (axis_rad, len, thickness_m) = b.long_axis();
        Self {
            centre: b.xy(),
            axis_rad,
            half_len_m: len / 2.0,
            thickness_m,
            z_min: b.z_min(),
            z_max: b.z_max(),
            cuts: Vec::new(),
        }
    }
    fn u(&self) -> Vec2 {
        Vec2::new(self.axis_rad.cos(), self.axis_rad.sin())
    }
    /// (along, across) of a point in the wall's frame.
    fn local(&self, p: Vec2) -> (f64, f64) {
        let d = p - self.centre;
        (d.dot(self.u()), d.dot(self.u().perp()))
    }
    fn piece(&self, s0: f64, s1: f64, z_min: f64, z_max: f64) -> Structure {
        structure(
            StructureKind::Wall,
            self.centre + self.u() * ((s0 + s1) / 2.0),
            z_min,
            z_max,
            s1 - s0,
            self.thickness_m,
            self.axis_rad,
        )
    }
    /// The wall less its openings: full-height pieces between cuts, header pieces above frames.
    fn pieces(mut self) -> Vec<Structure> {
        self.cuts.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out = Vec::new();
        let mut s = -self.half_len_m;
        for &(c0, c1, top) in &self.cuts {
            let c0 = c0.max(-self.half_len_m);
            let c1 = c1.min(self.half_len_m);
            if c0 - s > MIN_PIECE_M {
                out.push(self.piece(s, c0, self.z_min, self.z_max));
            }
            let from = c0.max(s);
            if c1 - from > MIN_PIECE_M && self.z_max - top > MIN_PIECE_M {
                out.push(self.piece(from, c1, top, self.z_max));
            }
            s = s.max(c1);
        }
        if self.half_len_m - s > MIN_PIECE_M {
            out.push(self.piece(s, self.half_len_m, self.z_min, self.z_max));
        }
        out
    }
}

/// Import an `object_list.txt` (and optionally a VLA-3D attribute CSV) into a drivable scene.
pub fn import_object_list(
    text: &str,
    attributes: Option<&str>,
    name: &str,
) -> Result<Scene, ImportError> {
    let mut boxes = Vec::new();
    let mut seen: HashMap<u32, usize> = HashMap::new();
    for (i, raw) in text.lines().enumerate() {
        if let Some(b) = parse_line(i + 1, raw)? {
            if let Some(first) = seen.insert(b.id, b.line) {
                return Err(ImportError::List {
                    line: b.line,
                    message: format!("duplicate object id {} (first on line {first})", b.id),
                });
            }
            boxes.push(b);
        }
    }
    let colours = attributes
        .map(parse_attributes)
        .transpose()?
        .unwrap_or_default();

    let mut floors = Vec::new();
    let mut ceilings = Vec::new();
    let mut walls: Vec<WallCut> = Vec::new();
    let mut frames = Vec::new();
    let mut doors = Vec::new();
    let mut objects = Vec::new();
    for b in &boxes {
        match role_of(&b.label) {
            Role::Floor => floors.push(b),
            Role::Ceiling => ceilings.push(b),
            Role::Wall => walls.push(WallCut::from_box(b)),
            Role::DoorFrame => frames.push(b),
            Role::Door => doors.push(b),
            Role::Object => objects.push(b),
        }
    }

    let mut structures = Vec::new();
    let as_structure = |kind, b: &ListBox| Structure {
        kind,
        centre: b.centre,
        size: b.size,
        heading_rad: b.heading_rad,
        synthesised: false,
    };
    structures.extend(floors.iter().map(|b| as_structure(StructureKind::Floor, b)));
    structures.extend(
        ceilings
            .iter()
            .map(|b| as_structure(StructureKind::Ceiling, b)),
    );

    let mut door_used = vec![false; doors.len()];
    let (mut open_count, mut closed_count) = (0usize, 0usize);
    for f in &frames {
        let (frame_axis, frame_len, frame_depth) = f.long_axis();
        // The wall it stands in: parallel, and the frame's centre on (or just off) the footprint.
        let host = walls
            .iter_mut()
            .filter(|w| axis_diff_rad(w.axis_rad, frame_axis) <= FRAME_WALL_MAX_AXIS_DIFF_RAD)
            .filter_map(|w| {
                let (along, across) = w.local(f.xy());
                let off = across.abs() - w.thickness_m / 2.0;
                (off <= FRAME_IN_WALL_MAX_OFFSET_M && along.abs() <= w.half_len_m).then_some((
                    across.abs(),
                    along,
                    w,
                ))
            })
            .min_by(|a, b| a.0.total_cmp(&b.0));
        let axis = match host {
            Some((_, along, w)) => {
                w.cuts
                    .push((along - frame_len / 2.0, along + frame_len / 2.0, f.z_max()));
                w.axis_rad
            }
            None => {
                tracing::warn!(
                    line = f.line,
                    "door frame stands in no wall; kept free-standing"
                );
                frame_axis
            }
        };
        let u = Vec2::new(axis.cos(), axis.sin());
        let opening_w = (frame_len - 2.0 * JAMB_THICKNESS_M).max(MIN_PIECE_M);
        for side in [-1.0, 1.0] {
            structures.push(structure(
                StructureKind::Jamb,
                f.xy() + u * (side * (frame_len - JAMB_THICKNESS_M) / 2.0),
                f.z_min(),
                f.z_max(),
                JAMB_THICKNESS_M,
                frame_depth,
                axis,
            ));
        }
        let door = doors
            .iter()
            .enumerate()
            .filter(|(k, _)| !door_used[*k])
            .map(|(k, d)| (k, d.xy().distance(f.xy())))
            .filter(|(_, dist)| *dist <= DOOR_TO_FRAME_MAX_DIST_M)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(k, _)| k);
        let opening_h = match door {
            Some(k) => doors[k].size[2].min(f.size[2]),
            None => f.size[2] - LINTEL_DEFAULT_HEIGHT_M,
        };
        let opening_top = f.z_min() + opening_h;
        if f.z_max() - opening_top > MIN_PIECE_M {
            structures.push(structure(
                StructureKind::Lintel,
                f.xy(),
                opening_top,
                f.z_max(),
                opening_w,
                frame_depth,
                axis,
            ));
        }
        if let Some(k) = door {
            door_used[k] = true;
            let d = doors[k];
            let (door_axis, _, door_thickness) = d.long_axis();
            if axis_diff_rad(door_axis, frame_axis) <= CLOSED_DOOR_MAX_AXIS_DIFF_RAD {
                closed_count += 1;
                structures.push(structure(
                    StructureKind::Door,
                    f.xy(),
                    f.z_min(),
                    opening_top,
                    opening_w,
                    door_thickness,
                    axis,
                ));
            } else {
                open_count += 1;
                structures.push(as_structure(StructureKind::Door, d));
            }
        }
    }
    for (k, d) in doors.iter().enumerate() {
        if !door_used[k] {
            tracing::warn!(
                line = d.line,
                "door has no frame within {DOOR_TO_FRAME_MAX_DIST_M} m; kept where it stands"
            );
            structures.push(as_structure(StructureKind::Door, d));
        }
    }
    let had_walls = !walls.is_empty();
    for w in walls {
        structures.extend(w.pieces());
    }
    if !had_walls {
        structures.extend(perimeter_walls(&floors, &ceilings, &objects));
    }

    let walls_now: Vec<&Structure> = structures
        .iter()
        .filter(|s| s.kind == StructureKind::Wall)
        .collect();
    let objects: Vec<SceneObject> = objects
        .iter()
        .map(|b| {
            let attr = colours.get(&b.id).cloned().unwrap_or_default();
            let colour = attr
                .rgb
                .or_else(|| attr.word.as_deref().and_then(colour_of_word))
                .unwrap_or_else(|| default_class_colour(&b.label));
            let mut o = SceneObject {
                id: b.id,
                label: b.label.clone(),
                centre: b.centre,
                size: b.size,
                heading_rad: b.heading_rad,
                colour,
                colour_name: attr.word,
                attributes: Default::default(),
            };
            let bb = o.bbox();
            let on_wall_face = b.size[0].min(b.size[1]) <= WALL_MOUNT_MAX_DEPTH_M
                && bb.z_min() >= WALL_MOUNT_MIN_BOTTOM_M
                && walls_now
                    .iter()
                    .any(|w| footprint_gap_m(&bb, &w.bbox()) <= WALL_MOUNT_MAX_GAP_M);
            if on_wall_face {
                o.attributes
                    .insert(MOUNTING_KEY.to_string(), MOUNTING_WALL.to_string());
            }
            o
        })
        .collect();
    let description = format!(
        "Imported from object_list.txt: {} objects, {} structures; {} door openings ({} open, {} closed){}.",
        objects.len(),
        structures.len(),
        frames.len(),
        open_count,
        closed_count,
        if had_walls {
            ""
        } else {
            "; perimeter walls synthesised from the floor box"
        }
    );
    let mut scene = Scene {
        name: name.to_string(),
        description: Some(description),
        spawn: Spawn::default(),
        objects,
        structures,
        traversable: None,
    };
    // Staircases and stair rails get their physical form (issue #17).
    for warning in super::levels::resolve(&mut scene) {
        tracing::warn!(scene = name, "{warning}");
    }
    Ok(scene)
}

/// Four walls standing on the inside of the floor box's edges (or around the objects when there is
/// no floor box), as tall as the ceiling's underside.
fn perimeter_walls(
    floors: &[&ListBox],
    ceilings: &[&ListBox],
    objects: &[&ListBox],
) -> Vec<Structure> {
    let height = ceilings
        .iter()
        .map(|c| c.z_min())
        .fold(f64::INFINITY, f64::min);
    let height = if height.is_finite() && height > 0.5 {
        height
    } else {
        DEFAULT_WALL_HEIGHT_M
    };
    let biggest_floor = floors
        .iter()
        .max_by(|a, b| (a.size[0] * a.size[1]).total_cmp(&(b.size[0] * b.size[1])));
    let (centre, half, yaw) = match biggest_floor {
        Some(f) => (
            f.xy(),
            Vec2::new(f.size[0] / 2.0, f.size[1] / 2.0),
            f.heading_rad,
        ),
        None => {
            let (mut lo, mut hi) = (
                Vec2::new(f64::INFINITY, f64::INFINITY),
                Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
            );
            for o in objects {
                let (hl, hw) = (o.size[0] / 2.0, o.size[1] / 2.0);
                for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                    let p = o.xy() + Vec2::new(sx * hl, sy * hw).rotated(o.heading_rad);
                    lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
                    hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
                }
            }
            if !lo.x.is_finite() {
                return Vec::new();
            }
            let m = NO_FLOOR_MARGIN_M + PERIMETER_WALL_THICKNESS_M;
            ((lo + hi) * 0.5, (hi - lo) * 0.5 + Vec2::new(m, m), 0.0)
        }
    };
    let t = PERIMETER_WALL_THICKNESS_M;
    let mut out = Vec::new();
    // Walls along the local x edges (length 2*half.x) and the local y edges (length 2*half.y).
    for (offset, len, along_yaw) in [
        (Vec2::new(0.0, half.y - t / 2.0), 2.0 * half.x, yaw),
        (Vec2::new(0.0, -(half.y - t / 2.0)), 2.0 * half.x, yaw),
        (
            Vec2::new(half.x - t / 2.0, 0.0),
            2.0 * half.y,
            yaw + FRAC_PI_2,
        ),
        (
            Vec2::new(-(half.x - t / 2.0), 0.0),
            2.0 * half.y,
            yaw + FRAC_PI_2,
        ),
    ] {
        let mut s = structure(
            StructureKind::Wall,
            centre + offset.rotated(yaw),
            0.0,
            height,
            len,
            t,
            along_yaw,
        );
        s.synthesised = true;
        out.push(s);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_with_spaces_quotes_and_comments() {
        let text = "# exported\n\n3 1 2 0.5 1 1 1 0.1 \"potted plant\"\r\n4 1 2 0.5 1 1 1 0 lamp\n";
        let s = import_object_list(text, None, "t").unwrap();
        assert_eq!(s.objects.len(), 2);
        assert_eq!(s.objects[0].label, "potted plant");
        assert_eq!(s.objects[1].label, "lamp");
    }

    #[test]
    fn parse_errors_name_the_line_and_field() {
        let e = import_object_list(
            "1 0 0 0 1 1 1 0 \"a\"\n2 0 zero 0 1 1 1 0 \"b\"\n",
            None,
            "t",
        )
        .unwrap_err()
        .to_string();
        assert_eq!(e, "line 2: y `zero` is not a number");
        let e = import_object_list("1 0 0 0 1 1\n", None, "t")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("line 1: expected 9 fields"), "{e}");
        let e = import_object_list("1 0 0 0 1 1 1 0 \"a\"\n1 0 0 0 1 1 1 0 \"b\"\n", None, "t")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "line 2: duplicate object id 1 (first on line 1)");
        let e = import_object_list("1 0 0 nan 1 1 1 0 \"a\"\n", None, "t")
            .unwrap_err()
            .to_string();
        assert_eq!(e, "line 1: z `nan` is not finite");
    }

    #[test]
    fn axes_not_headings_decide_closed() {
        // A door in line with its frame, but described with length and width swapped.
        assert!(axis_diff_rad(0.0 + FRAC_PI_2, 0.0) > 1.5);
        let frame = "1 0 0 1.1 1.05 0.2 2.2 0 \"door frame\"\n";
        let wall = "0 0 0 1.35 6 0.15 2.7 0 \"wall\"\n";
        let swapped = "2 0 0 1.05 0.05 0.9 2.1 1.5707963 \"door\"\n";
        let s = import_object_list(&format!("{wall}{frame}{swapped}"), None, "t").unwrap();
        let door = s
            .structures
            .iter()
            .find(|s| s.kind == StructureKind::Door)
            .unwrap();
        // Closed: fills the opening along the wall.
        assert!((door.size[0] - (1.05 - 2.0 * JAMB_THICKNESS_M)).abs() < 1e-9);
        assert!(door.heading_rad.abs() < 1e-9);
    }

    #[test]
    fn wall_is_cut_with_header_above_the_frame() {
        let text = "0 0 0 1.35 6 0.15 2.7 0 \"wall\"\n1 1 0 1.1 1.05 0.2 2.2 0 \"door frame\"\n";
        let s = import_object_list(text, None, "t").unwrap();
        let walls: Vec<_> = s
            .structures
            .iter()
            .filter(|s| s.kind == StructureKind::Wall)
            .collect();
        assert_eq!(walls.len(), 3);
        let total: f64 = walls
            .iter()
            .filter(|w| w.size[2] > 2.0)
            .map(|w| w.size[0])
            .sum();
        assert!((total - (6.0 - 1.05)).abs() < 1e-9, "{total}");
        let header = walls.iter().find(|w| w.size[2] < 1.0).unwrap();
        assert!((header.centre[2] - (2.2 + 2.7) / 2.0).abs() < 1e-9);
        // No door: the lintel is 0.1 m deep under the frame top.
        let lintel = s
            .structures
            .iter()
            .find(|s| s.kind == StructureKind::Lintel)
            .unwrap();
        assert!((lintel.size[2] - LINTEL_DEFAULT_HEIGHT_M).abs() < 1e-9);
        assert_eq!(
            s.structures
                .iter()
                .filter(|s| s.kind == StructureKind::Jamb)
                .count(),
            2
        );
    }

    #[test]
    fn attribute_csv_is_lenient_about_columns_strict_about_numbers() {
        let csv = "region_id,object_color_scheme1,object_id,object_color_b1,object_color_g1,object_color_r1\n0,navy,7,200,80,40\n0,_,8,_,_,_\n";
        let a = parse_attributes(csv).unwrap();
        assert_eq!(a[&7].rgb, Some(Rgb(40, 80, 200)));
        assert_eq!(a[&7].word.as_deref(), Some("blue"));
        assert_eq!(a[&8], ColourAttr::default());
        let bad = "object_id,object_color_r1,object_color_g1,object_color_b1\n7,40,eighty,200\n";
        let e = parse_attributes(bad).unwrap_err().to_string();
        assert_eq!(
            e,
            "attribute file line 2: object_color_g1 `eighty` is not a number"
        );
        let bad = "object_id,object_color_r1,object_color_g1,object_color_b1\n7,40,300,200\n";
        assert!(
            parse_attributes(bad)
                .unwrap_err()
                .to_string()
                .contains("outside 0..255")
        );
    }

    #[test]
    fn class_colours_fall_back_to_generic() {
        assert_eq!(default_class_colour("Office_Chair"), Rgb(30, 30, 30));
        assert_eq!(default_class_colour("dining chair"), Rgb(130, 85, 50));
        assert_eq!(default_class_colour("sculpture"), GENERIC_COLOUR);
    }
}
