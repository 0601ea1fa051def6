//! The importer for the challenge's `object_list.txt` (`id x y z length width height heading
//! "label"`, map frame, metres, z the box centre, heading the yaw of the length edge), or a VLA-3D
//! `<scene>_object_result.csv` read as the object list ([`vla3d`]), with an optional attribute file
//! (`--attributes`) for colours. It turns a flat list of boxes into a drivable [`Scene`]:
//!
//! - `floor` becomes a Floor structure, `ceiling` a Ceiling structure; carpets and other boxes whose top
//!   is under [`FLOOR_TOP_MAX_M`](super::scene::FLOOR_TOP_MAX_M) stay objects (a question may name
//!   them; the obstacle rules in `scene.rs` drive over them);
//! - walls become Wall structures; a `door frame` standing in a wall cuts an opening through it (the
//!   wall split into pieces either side, plus a header piece above the frame), keeping two Jamb
//!   structures at the frame's ends and a Lintel from the opening top to the frame top. A frame
//!   given in pieces (two posts and a header, as scanned layouts have them) is joined first
//!   ([`frames`]);
//! - a `door` matched to a frame (the nearest within [`DOOR_TO_FRAME_MAX_DIST_M`]) is
//!   - a **doorway** (an opening, no leaf) when its box spans the wall's thickness: parallel to the
//!     frame, centred on it, and at least [`DOORWAY_MIN_DEPTH_FRACTION`] of the wall's thickness deep
//!     (and at least [`DOORWAY_MIN_DEPTH_M`]); scanned layouts label the doorway's volume `door`;
//!   - **closed** (a Door structure filling the opening) when its long horizontal axis lies within
//!     [`CLOSED_DOOR_MAX_AXIS_DIFF_RAD`] of its frame's and it stands in the frame (centre within
//!     [`DOOR_IN_FRAME_MAX_OFFSET_M`] of the frame's faces). Axes are compared, never raw headings:
//!     real lists give a closed door a heading 90 degrees off its frame's, with length and width
//!     swapped;
//!   - otherwise **open** (a Door structure where it stands, the opening passable): swung, or ajar
//!     beside its frame;
//! - a `door` with no frame that stands in a wall cuts the wall as a frame would: a doorway if it
//!   spans the wall's thickness (as above), else a closed leaf; one in no wall is kept where it
//!   stands; a box labelled `doorway` is an opening in the wall it stands in;
//! - things hung on a wall face (thinner than [`WALL_MOUNT_MAX_DEPTH_M`], within
//!   [`WALL_MOUNT_MAX_GAP_M`] of a wall, bottom above [`WALL_MOUNT_MIN_BOTTOM_M`]: light switches,
//!   mirrors, windows) get the attribute `mounting: wall` and are no obstacles; paintings and wall
//!   lamps above 1.25 m are no obstacles anyway; all stay objects so questions can name them;
//! - a list with no walls gets four perimeter walls from its floor box, marked `synthesised`.
//!
//! What real lists contain, and what the importer makes of it (each an [`ImportWarning`] naming the
//! line, logged and counted in the scene description, or an [`ImportError`] naming the line):
//!
//! | quirk | outcome |
//! |---|---|
//! | duplicated id | renumbered to the next id above the list's largest, warning naming both lines (refusing would lose a whole scene to one export slip; the box itself is sound) |
//! | `remove`, `delete` ([`ARTEFACT_LABELS`]) | dropped, warning: an annotator's struck-out box is no thing |
//! | `object`, `unknown` ([`ANONYMOUS_LABELS`]) | kept as an obstacle under its own label, warning: it blocks and is seen, but no question can usefully name it |
//! | labels with capitals, spaces, `_` | roles decided on the normalised label, the label text kept |
//! | zero size | [`MIN_SIZE_M`], warning; a negative size is an error |
//! | a coordinate or size beyond [`MAX_COORDINATE_M`] | error |
//! | a door longer than [`DOOR_MAX_LENGTH_M`] | dropped, warning: no door is that long (a mislabelled wall or region box) |
//! | a wall thicker than [`WALL_MAX_THICKNESS_M`] | dropped, warning: the bounding box of a bent wall, which as a block would fill rooms |
//! | a door without a frame | see above, warning |
//! | a door spanning a wall's thickness | a doorway, warning |
//! | a door or frame sharing under [`FRAME_WALL_MIN_HEIGHT_SHARE`] of its height with a wall | stands in no wall (an upper level's door cuts no ground-floor wall); a cut keeps the wall below the opening |
//! | an open door box deeper than [`OPEN_LEAF_MAX_DEPTH_M`] | a leaf along its diagonal from the hinge (`open_leaf`), not a block filling the doorway |
//! | a wall rising past the ground storey ([`STOREY_WALL_MAX_TOP_M`]) through a ground-floor room's interior | the upper storey's wall: its ground part left out, warning (`storey_wall_over_a_room`) |
//! | a floor covering ([`FLOOR_COVERING_LABELS`]) reaching the obstacle height | flattened to [`FLOOR_COVERING_THICKNESS_M`], warning: driven over |
//! | an object of an upper level with no floor beneath it | kept (overhead to the robot, seen by camera and lidar), warning |
//! | bad number, missing field, unclosed quote | error |
//!
//! ```
//! use embodied_nav_mcp::sim::import::import_object_list;
//! let scene = import_object_list("0 1 0 0.45 0.5 0.5 0.9 0 \"office chair\"\n", None, "one")?;
//! assert_eq!(scene.objects[0].label, "office chair");
//! assert_eq!(scene.structures.len(), 4); // synthesised perimeter walls
//! # Ok::<(), embodied_nav_mcp::sim::import::ImportError>(())
//! ```

mod frames;
mod list;
pub mod spawn;
pub mod vla3d;

use std::collections::HashMap;
use std::f64::consts::{FRAC_PI_2, PI};
use std::path::PathBuf;

use super::colours::colour_of_word;
use super::scene::{
    FLOOR_TOP_MAX_M, MOUNTING_KEY, MOUNTING_WALL, OVERHEAD_BOTTOM_MIN_M, Rgb, Scene, SceneObject,
    Spawn, Structure, StructureKind, footprint_gap_m,
};
use crate::geometry::Vec2;
use list::{ListBox, Role, Warnings, axis_diff_rad, is_anonymous, normalised, parse_line, role_of};
use vla3d::ColourAttr;

pub use frames::{
    FRAME_PIECE_MAX_GAP_M, FRAME_POST_MAX_LEN_M, FRAME_POST_MIN_HEIGHT_M, FRAME_POST_PAIR_MAX_M,
    FRAME_POST_PAIR_MIN_M,
};
pub use list::{
    ANONYMOUS_LABELS, ARTEFACT_LABELS, ImportError, ImportWarning, MAX_COORDINATE_M, MIN_SIZE_M,
};
pub use spawn::{SpawnChoice, SpawnReport, apply_spawn};

/// A door is closed when its long horizontal axis is within this angle of its frame's (15 degrees).
pub const CLOSED_DOOR_MAX_AXIS_DIFF_RAD: f64 = 15.0 * PI / 180.0;
/// ... and its centre at most this far outside the frame's (or wall's) faces (ours: a leaf closed in
/// its frame is centred on it within fitting noise; an ajar leaf's box stands out into the room).
pub const DOOR_IN_FRAME_MAX_OFFSET_M: f64 = 0.15;
/// A door box in a wall is a doorway (the opening's volume) when it is at least this fraction of
/// the wall's thickness deep (ours: a leaf is thinner than its wall; a doorway box spans it, less
/// fitting noise) ...
pub const DOORWAY_MIN_DEPTH_FRACTION: f64 = 0.8;
/// ... and at least this deep (ours: a leaf is 0.035-0.05 m, with handles and scan noise up to about
/// 0.08 m; scanned walls can be thinner than a leaf's box).
pub const DOORWAY_MIN_DEPTH_M: f64 = 0.1;
/// A `door` longer than this is no door and is dropped (ours: a double garage door is about 3.2 m).
pub const DOOR_MAX_LENGTH_M: f64 = 4.0;
/// A `wall` box thicker than this is dropped (ours: real walls are at most about 0.45 m; a deeper box
/// is the bounding box of a bent or L-shaped wall mesh, whose shape the list does not give, and as a
/// solid block it would fill the rooms it bounds).
pub const WALL_MAX_THICKNESS_M: f64 = 0.6;
/// A door frame stands in a wall when their long axes agree within this angle.
pub const FRAME_WALL_MAX_AXIS_DIFF_RAD: f64 = 15.0 * PI / 180.0;
/// ... and the frame's centre is at most this far outside the wall's footprint (list jitter).
pub const FRAME_IN_WALL_MAX_OFFSET_M: f64 = 0.15;
/// ... and at least this fraction of the frame's (or door's) height is within the wall's (ours: a
/// door in its wall shares all of it, less fitting noise; an upper level's door above a
/// ground-floor wall shares none, and must not open the ground floor's wall beneath it).
pub const FRAME_WALL_MIN_HEIGHT_SHARE: f64 = 0.5;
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
/// Wall-mounted: at most this thick across the wall ...
pub const WALL_MOUNT_MAX_DEPTH_M: f64 = 0.1;
/// ... at most this far from a wall's footprint ...
pub const WALL_MOUNT_MAX_GAP_M: f64 = 0.05;
/// ... and hung this high or higher (a skirting radiator is an obstacle).
pub const WALL_MOUNT_MIN_BOTTOM_M: f64 = 0.5;
/// An object whose bottom is this far or more above the ground floor's top belongs to an upper level
/// (ours: above a door's height; a ground storey is 2.2 m or more) unless it hangs from a ceiling ...
pub const UPPER_LEVEL_MIN_BOTTOM_M: f64 = 2.0;
/// ... which it does when its top is within this of a covering ceiling box's underside (ours: lamp
/// boxes reach into the ceiling box by fitting noise) ...
pub const HANGING_SLACK_M: f64 = 0.3;
/// ... and it has a floor beneath it when an upper floor box under its centre has its top at most
/// this far above the object's bottom (ours: fitting noise between a slab and what stands on it).
pub const SUPPORT_SLACK_M: f64 = 0.3;
/// Wall pieces shorter than this left over by a cut are dropped.
const MIN_PIECE_M: f64 = 0.01;

/// Arguments of `sim import`.
#[derive(clap::Args, Debug)]
pub struct ImportArgs {
    /// The challenge's object_list.txt, or a VLA-3D `<scene>_object_result.csv` read as the list
    /// (told by its header or its `.csv` extension).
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
    /// Where the robot starts: `origin` (the challenge's map origin, the default), `auto` (a free
    /// point of the lowest floor with the most room, in its largest free area), or `X,Y[,YAW]`.
    #[arg(long, default_value = "origin")]
    pub spawn: SpawnChoice,
}

/// What the importer read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputFormat {
    /// The challenge's `object_list.txt`.
    ObjectList,
    /// A VLA-3D `<scene>_object_result.csv`.
    Vla3dCsv,
}

impl InputFormat {
    fn describe(self) -> &'static str {
        match self {
            Self::ObjectList => "object_list.txt",
            Self::Vla3dCsv => "a VLA-3D object CSV",
        }
    }
}

/// An imported scene and what the importer tolerated on the way.
#[derive(Debug, Clone)]
pub struct Imported {
    pub scene: Scene,
    pub format: InputFormat,
    /// Each tolerated quirk, with its line.
    pub warnings: Vec<ImportWarning>,
    /// Boxes of the input that are in the scene neither as object nor structure.
    pub dropped: usize,
}

/// Import an `object_list.txt`, or a VLA-3D object CSV (told by its header), with optionally a
/// VLA-3D attribute CSV for colours, into a drivable scene (warnings logged).
pub fn import_object_list(
    text: &str,
    attributes: Option<&str>,
    name: &str,
) -> Result<Scene, ImportError> {
    import_text(text, attributes, name).map(|i| i.scene)
}

/// [`import_object_list`] with its warnings, the format told by the text's first line.
pub fn import_text(
    text: &str,
    attributes: Option<&str>,
    name: &str,
) -> Result<Imported, ImportError> {
    let format = if vla3d::looks_like_vla3d(text) {
        InputFormat::Vla3dCsv
    } else {
        InputFormat::ObjectList
    };
    import_as(format, text, attributes, name)
}

/// Import a text of a given format. A VLA-3D CSV gives its own colours; an attribute file's, when
/// given too, override them object by object.
pub fn import_as(
    format: InputFormat,
    text: &str,
    attributes: Option<&str>,
    name: &str,
) -> Result<Imported, ImportError> {
    let mut warnings = Warnings::default();
    let (boxes, mut colours) = match format {
        InputFormat::ObjectList => {
            let mut boxes = Vec::new();
            for (i, raw) in text.lines().enumerate() {
                if let Some(b) = parse_line(i + 1, raw, &mut warnings)? {
                    boxes.push(b);
                }
            }
            (boxes, HashMap::new())
        }
        InputFormat::Vla3dCsv => {
            let o = vla3d::parse_objects(text, &mut warnings)?;
            (o.boxes, o.colours)
        }
    };
    if let Some(a) = attributes {
        colours.extend(vla3d::parse_attributes(a)?);
    }
    assemble(boxes, colours, name, format, warnings)
}

/// Give every duplicated id the next free id above the list's largest.
fn renumber_duplicates(
    boxes: &mut [ListBox],
    colours: &HashMap<u32, ColourAttr>,
    warnings: &mut Warnings,
) {
    let mut next = boxes
        .iter()
        .map(|b| b.id)
        .max()
        .map_or(0, |m| m.saturating_add(1));
    let mut seen: HashMap<u32, usize> = HashMap::new();
    for b in boxes.iter_mut() {
        if let Some(&first) = seen.get(&b.id) {
            let message = format!(
                "duplicate object id {} (first on line {first}): renumbered {next}{}",
                b.id,
                if colours.contains_key(&b.id) {
                    "; its attribute colour goes to the first"
                } else {
                    ""
                }
            );
            warnings.push(b.line, message);
            b.id = next;
            next = next.saturating_add(1);
        }
        seen.insert(b.id, b.line);
    }
}

/// Labels of floor coverings, after normalisation: whatever their box, they lie on the floor.
pub const FLOOR_COVERING_LABELS: &[&str] = &[
    "carpet",
    "carpets",
    "rug",
    "rugs",
    "mat",
    "mats",
    "doormat",
    "door mat",
    "bath mat",
    "floor mat",
];
/// A floor covering whose box reaches the planner's obstacle height is given this thickness, its
/// bottom kept (ours: a thick rug is 2-3 cm; a scanned carpet's box is deeper by the floor's
/// unevenness, or reaches the ceiling when its segment bled into the walls, and as a block it would
/// fill the room it lies in).
pub const FLOOR_COVERING_THICKNESS_M: f64 = 0.03;

/// Floor coverings ([`FLOOR_COVERING_LABELS`]) standing on the ground floor (bottom under
/// [`OVERHEAD_BOTTOM_MIN_M`]) whose box reaches [`FLOOR_TOP_MAX_M`] are flattened to
/// [`FLOOR_COVERING_THICKNESS_M`], with a warning naming the line: the robot drives over a carpet.
fn flatten_floor_coverings(boxes: &mut [ListBox], warnings: &mut Warnings) {
    for b in boxes.iter_mut() {
        let covering = FLOOR_COVERING_LABELS.contains(&normalised(&b.label).as_str());
        if !covering || b.z_min() >= OVERHEAD_BOTTOM_MIN_M || b.z_max() < FLOOR_TOP_MAX_M {
            continue;
        }
        let (bottom, height) = (b.z_min(), b.size[2]);
        b.size[2] = FLOOR_COVERING_THICKNESS_M;
        b.centre[2] = bottom + FLOOR_COVERING_THICKNESS_M / 2.0;
        warnings.push(
            b.line,
            format!(
                "`{}` is a floor covering {height:.2} m high: flattened to {FLOOR_COVERING_THICKNESS_M} m on its bottom (driven over)",
                b.label
            ),
        );
    }
}

/// A wall box whose top is more than this above the ground floor's top reaches into the storey
/// above (ours: a ground storey is 2.4-3.0 m high; its walls' boxes end at its ceiling, about 2.8 m
/// in the HM3D house).
pub const STOREY_WALL_MAX_TOP_M: f64 = 3.3;
/// A point of a wall's centre line at least this far inside a ground floor box, from every edge,
/// stands in that room's interior (ours: scanned layouts give each room its own floor box, and a
/// room's walls lie along its edges, within their own thickness and fitting noise).
pub const WALL_IN_ROOM_MIN_DEPTH_M: f64 = 0.5;
/// Where along a wall (fractions of its half length from the centre) it is tested for standing in
/// a room's interior ...
const WALL_SAMPLES: [f64; 5] = [-0.8, -0.4, 0.0, 0.4, 0.8];
/// ... and at least this many of those points inside one floor box make it run through that room
/// (ours: one alone may be a wall's end poking into a skewed neighbour's floor box).
pub const WALL_IN_ROOM_MIN_SAMPLES: usize = 2;

/// A wall box rising past the ground storey ([`STOREY_WALL_MAX_TOP_M`]) whose centre line runs
/// through a ground-floor room's interior ([`WALL_IN_ROOM_MIN_SAMPLES`] of its points
/// [`WALL_IN_ROOM_MIN_DEPTH_M`] inside one ground floor box)
/// is the storey above's wall: its box reaches down to the ground floor (a two-storey wall mesh's
/// bounding box), but the room's floor runs on under it, so on the ground floor it stands nowhere.
/// Returns the wall with its bottom raised to the ground storey's height (the lowest ceiling over
/// it, else [`DEFAULT_WALL_HEIGHT_M`] above the ground floor); `None` for every other wall.
fn storey_wall_over_a_room(wall: &ListBox, boxes: &[ListBox]) -> Option<ListBox> {
    let floors: Vec<&ListBox> = boxes
        .iter()
        .filter(|b| role_of(&b.label) == Role::Floor)
        .collect();
    let ground_top = floors
        .iter()
        .map(|f| f.z_max())
        .fold(f64::INFINITY, f64::min);
    // Only a wall reaching down into the ground storey's obstacle band; an upper storey's wall
    // boxed from its own floor up is overhead already.
    if !ground_top.is_finite()
        || wall.z_max() - ground_top <= STOREY_WALL_MAX_TOP_M
        || wall.z_min() - ground_top > OVERHEAD_BOTTOM_MIN_M
    {
        return None;
    }
    let ground: Vec<&&ListBox> = floors
        .iter()
        .filter(|f| f.z_max() <= ground_top + spawn::GROUND_FLOOR_MAX_RISE_M)
        .collect();
    let (axis, len, _) = wall.long_axis();
    let u = Vec2::new(axis.cos(), axis.sin());
    let samples: Vec<Vec2> = WALL_SAMPLES
        .iter()
        .map(|t| wall.xy() + u * (t * len / 2.0))
        .collect();
    let in_a_room = ground.iter().any(|f| {
        samples
            .iter()
            .filter(|p| f.footprint_contains(**p, -WALL_IN_ROOM_MIN_DEPTH_M))
            .count()
            >= WALL_IN_ROOM_MIN_SAMPLES
    });
    if !in_a_room {
        return None;
    }
    let storey_top = boxes
        .iter()
        .filter(|c| role_of(&c.label) == Role::Ceiling && c.footprint_contains(wall.xy(), 0.0))
        .map(|c| c.z_min())
        .filter(|z| *z > ground_top + OVERHEAD_BOTTOM_MIN_M && *z < wall.z_max())
        .fold(f64::INFINITY, f64::min);
    let bottom = if storey_top.is_finite() {
        storey_top
    } else {
        ground_top + DEFAULT_WALL_HEIGHT_M
    };
    let mut upper = wall.clone();
    upper.size[2] = wall.z_max() - bottom;
    upper.centre[2] = (wall.z_max() + bottom) / 2.0;
    Some(upper)
}

/// Walls box `b` (`half_len_m` along `axis`) stands in: parallel within
/// [`FRAME_WALL_MAX_AXIS_DIFF_RAD`], centre within [`FRAME_IN_WALL_MAX_OFFSET_M`] of the wall's
/// faces, overlapping the wall along its length, and sharing at least
/// [`FRAME_WALL_MIN_HEIGHT_SHARE`] of its height with the wall's (an upper level's door over a
/// ground-floor wall stands in no ground-floor wall). (index, along, |across|), nearest the wall's
/// centre line first.
fn walls_holding(
    walls: &[WallCut],
    b: &ListBox,
    axis: f64,
    half_len_m: f64,
) -> Vec<(usize, f64, f64)> {
    let p = b.xy();
    let height = (b.z_max() - b.z_min()).max(MIN_PIECE_M);
    let mut out: Vec<(usize, f64, f64)> = walls
        .iter()
        .enumerate()
        .filter(|(_, w)| axis_diff_rad(w.axis_rad, axis) <= FRAME_WALL_MAX_AXIS_DIFF_RAD)
        .filter(|(_, w)| {
            let shared = b.z_max().min(w.z_max) - b.z_min().max(w.z_min);
            shared >= FRAME_WALL_MIN_HEIGHT_SHARE * height
        })
        .filter_map(|(k, w)| {
            let (along, across) = w.local(p);
            let off = across.abs() - w.thickness_m / 2.0;
            (off <= FRAME_IN_WALL_MAX_OFFSET_M && along.abs() < w.half_len_m + half_len_m)
                .then_some((k, along, across.abs()))
        })
        .collect();
    out.sort_by(|a, b| a.2.total_cmp(&b.2).then(a.0.cmp(&b.0)));
    out
}

/// An open door box deeper than this is the box around a leaf standing at an angle, not the leaf
/// (ours: a leaf is 0.035-0.05 m, with handles and scan noise up to about 0.08 m).
pub const OPEN_LEAF_MAX_DEPTH_M: f64 = 0.1;
/// Thickness of the leaf put in such a box.
pub const LEAF_THICKNESS_M: f64 = 0.04;

/// The Door structure of an open door `d` of a frame whose ends are `jambs`. A box no deeper than
/// [`OPEN_LEAF_MAX_DEPTH_M`] is the leaf itself. A deeper one is the bounding box of a leaf ajar at
/// an angle (scanned layouts box the leaf axis-aligned to their own fit, 0.2-0.6 m deep): the leaf
/// is the box's diagonal from its hinge, the corner nearest a jamb, [`LEAF_THICKNESS_M`] thick. As
/// the solid box it would fill the doorway it swings in; the leaf leaves the opening's other side
/// as free as the real door does.
fn open_leaf(d: &ListBox, jambs: [Vec2; 2]) -> Structure {
    let (_, _, depth) = d.long_axis();
    let solid = Structure {
        kind: StructureKind::Door,
        centre: d.centre,
        size: d.size,
        heading_rad: d.heading_rad,
        synthesised: false,
    };
    if depth <= OPEN_LEAF_MAX_DEPTH_M {
        return solid;
    }
    let c = d.xy();
    let (hl, hw) = (d.size[0] / 2.0, d.size[1] / 2.0);
    let corners = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
        .map(|(x, y)| c + Vec2::new(x, y).rotated(d.heading_rad));
    let gap = |p: Vec2| jambs[0].distance(p).min(jambs[1].distance(p));
    let Some(hinge) = corners
        .into_iter()
        .min_by(|a, b| gap(*a).total_cmp(&gap(*b)))
    else {
        return solid;
    };
    let run = (c - hinge) * 2.0;
    let len = run.norm();
    if len <= LEAF_THICKNESS_M {
        return solid;
    }
    structure(
        StructureKind::Door,
        c,
        d.z_min(),
        d.z_max(),
        len,
        LEAF_THICKNESS_M,
        run.y.atan2(run.x),
    )
}

/// Whether a door box `depth_m` deep spans a wall `wall_m` thick (a doorway, not a leaf).
fn spans_wall(depth_m: f64, wall_m: f64) -> bool {
    depth_m >= DOORWAY_MIN_DEPTH_M.max(DOORWAY_MIN_DEPTH_FRACTION * wall_m)
}

/// Turn the parsed boxes into a scene.
fn assemble(
    mut boxes: Vec<ListBox>,
    colours: HashMap<u32, ColourAttr>,
    name: &str,
    format: InputFormat,
    mut warnings: Warnings,
) -> Result<Imported, ImportError> {
    renumber_duplicates(&mut boxes, &colours, &mut warnings);
    flatten_floor_coverings(&mut boxes, &mut warnings);
    let mut dropped = 0usize;
    let mut floors = Vec::new();
    let mut ceilings = Vec::new();
    let mut walls: Vec<WallCut> = Vec::new();
    let mut frame_pieces = Vec::new();
    let mut doors = Vec::new();
    let mut doorways = Vec::new();
    let mut objects = Vec::new();
    for b in &boxes {
        match role_of(&b.label) {
            Role::Floor => floors.push(b),
            Role::Ceiling => ceilings.push(b),
            Role::Wall if b.long_axis().2 > WALL_MAX_THICKNESS_M => {
                dropped += 1;
                warnings.push(
                    b.line,
                    format!(
                        "`{}` is {:.2} m thick, thicker than any wall ({WALL_MAX_THICKNESS_M} m): the box of a bent wall, dropped",
                        b.label,
                        b.long_axis().2
                    ),
                );
            }
            Role::Wall => match storey_wall_over_a_room(b, &boxes) {
                Some(upper) => {
                    warnings.push(
                        b.line,
                        format!(
                            "`{}` rises {:.2} m, past the ground storey, and runs through a ground-floor room's floor: the upper storey's wall, its part below {:.2} m left out",
                            b.label,
                            b.z_max(),
                            upper.z_min()
                        ),
                    );
                    walls.push(WallCut::from_box(&upper));
                }
                None => walls.push(WallCut::from_box(b)),
            },
            Role::DoorFrame => frame_pieces.push(b.clone()),
            Role::Door if b.long_axis().1 > DOOR_MAX_LENGTH_M => {
                dropped += 1;
                warnings.push(
                    b.line,
                    format!(
                        "`{}` is {:.2} m long, longer than any door ({DOOR_MAX_LENGTH_M} m): dropped",
                        b.label,
                        b.long_axis().1
                    ),
                );
            }
            Role::Door => doors.push(b),
            Role::Doorway => doorways.push(b),
            Role::Artefact => {
                dropped += 1;
                warnings.push(
                    b.line,
                    format!("`{}` marks an annotation artefact: dropped", b.label),
                );
            }
            Role::Object => {
                if is_anonymous(&b.label) {
                    warnings.push(
                        b.line,
                        format!(
                            "`{}` names no class: kept as an anonymous obstacle that questions cannot usefully name",
                            b.label
                        ),
                    );
                }
                objects.push(b);
            }
        }
    }
    let frames = frames::join_frame_pieces(&frame_pieces, &mut warnings);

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
    let (mut open_count, mut closed_count, mut doorway_count) = (0usize, 0usize, 0usize);
    for f in &frames {
        let (frame_axis, frame_len, frame_depth) = f.long_axis();
        // The walls it stands in: parallel, and the frame's centre on (or just off) the footprint.
        let hosts = walls_holding(&walls, f, frame_axis, frame_len / 2.0);
        let axis = match hosts.first() {
            Some(&(k, _, _)) => walls[k].axis_rad,
            None => {
                warnings.push(
                    f.line,
                    "door frame stands in no wall: kept free-standing".into(),
                );
                frame_axis
            }
        };
        let wall_thickness = hosts
            .first()
            .map_or(frame_depth, |&(k, _, _)| walls[k].thickness_m);
        for &(k, along, _) in &hosts {
            walls[k].cuts.push(Cut {
                from: along - frame_len / 2.0,
                to: along + frame_len / 2.0,
                bottom: f.z_min(),
                top: f.z_max(),
            });
        }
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
            let (door_axis, _, door_depth) = d.long_axis();
            let parallel = axis_diff_rad(door_axis, frame_axis) <= CLOSED_DOOR_MAX_AXIS_DIFF_RAD;
            let across = (d.xy() - f.xy()).dot(u.perp()).abs();
            let in_frame =
                across <= frame_depth.max(wall_thickness) / 2.0 + DOOR_IN_FRAME_MAX_OFFSET_M;
            if parallel && in_frame && spans_wall(door_depth, wall_thickness) {
                doorway_count += 1;
                warnings.push(
                    d.line,
                    format!(
                        "`{}` spans its wall's thickness ({door_depth:.2} m deep in a {wall_thickness:.2} m wall): a doorway, imported as an opening",
                        d.label
                    ),
                );
            } else if parallel && in_frame {
                closed_count += 1;
                structures.push(structure(
                    StructureKind::Door,
                    f.xy(),
                    f.z_min(),
                    opening_top,
                    opening_w,
                    door_depth,
                    axis,
                ));
            } else {
                open_count += 1;
                let jambs = [
                    f.xy() - u * (frame_len / 2.0),
                    f.xy() + u * (frame_len / 2.0),
                ];
                structures.push(open_leaf(d, jambs));
            }
        }
    }
    // Doors without a frame, and boxes labelled doorway: what the wall they stand in makes of them.
    let unframed = doors
        .iter()
        .enumerate()
        .filter(|(k, _)| !door_used[*k])
        .map(|(_, d)| (*d, false))
        .chain(doorways.iter().map(|d| (*d, true)));
    for (d, named_doorway) in unframed {
        let (door_axis, door_len, door_depth) = d.long_axis();
        let hosts = walls_holding(&walls, d, door_axis, door_len / 2.0);
        let Some(&(host, _, _)) = hosts.first() else {
            if named_doorway {
                dropped += 1;
                warnings.push(
                    d.line,
                    format!("`{}` stands in no wall: nothing to open, dropped", d.label),
                );
            } else {
                open_count += 1;
                warnings.push(
                    d.line,
                    format!(
                        "door has no frame within {DOOR_TO_FRAME_MAX_DIST_M} m and stands in no wall: kept where it stands"
                    ),
                );
                structures.push(as_structure(StructureKind::Door, d));
            }
            continue;
        };
        let wall_thickness = walls[host].thickness_m;
        for &(k, along, _) in &hosts {
            walls[k].cuts.push(Cut {
                from: along - door_len / 2.0,
                to: along + door_len / 2.0,
                bottom: d.z_min(),
                top: d.z_max(),
            });
        }
        if named_doorway {
            doorway_count += 1;
        } else if spans_wall(door_depth, wall_thickness) {
            doorway_count += 1;
            warnings.push(
                d.line,
                format!(
                    "door without a frame spans its wall's thickness ({door_depth:.2} m deep in a {wall_thickness:.2} m wall): a doorway, imported as an opening"
                ),
            );
        } else {
            closed_count += 1;
            warnings.push(
                d.line,
                "door without a frame stands in a wall: a closed door, the wall cut behind it"
                    .into(),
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

    // Upper-level objects with no floor beneath them.
    let ground_top = floors
        .iter()
        .map(|f| f.z_max())
        .fold(f64::INFINITY, f64::min);
    let ground_top = if ground_top.is_finite() {
        ground_top
    } else {
        0.0
    };
    for b in &objects {
        if b.z_min() < ground_top + UPPER_LEVEL_MIN_BOTTOM_M {
            continue;
        }
        let hangs = ceilings.iter().any(|c| {
            c.footprint_contains(b.xy(), 0.0) && (c.z_min() - b.z_max()).abs() <= HANGING_SLACK_M
        });
        let supported = floors.iter().any(|f| {
            f.z_max() > ground_top + spawn::GROUND_FLOOR_MAX_RISE_M
                && f.footprint_contains(b.xy(), 0.0)
                && f.z_max() <= b.z_min() + SUPPORT_SLACK_M
        });
        if !hangs && !supported {
            warnings.push(
                b.line,
                format!(
                    "`{}` stands {:.2} m above the ground floor with no floor beneath it in the list: kept (overhead to the robot, seen by camera and lidar)",
                    b.label,
                    b.z_min() - ground_top
                ),
            );
        }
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
    let scene = Scene {
        name: name.to_string(),
        description: None,
        spawn: Spawn::default(),
        objects,
        structures,
        traversable: None,
    };
    let counts = DoorCounts {
        openings: frames.len(),
        open: open_count,
        closed: closed_count,
        doorways: doorway_count,
    };
    Ok(finish(scene, format, counts, !had_walls, warnings, dropped))
}

/// What the importer made of the doors, for the description.
struct DoorCounts {
    openings: usize,
    open: usize,
    closed: usize,
    doorways: usize,
}

/// The last step of every import, whatever the format: the scene is whole (objects and structures
/// made, spawn at the origin until `--spawn` says otherwise); what runs on every imported scene runs
/// here, then the description counts what was done.
fn finish(
    mut scene: Scene,
    format: InputFormat,
    doors: DoorCounts,
    synthesised_walls: bool,
    mut warnings: Warnings,
    dropped: usize,
) -> Imported {
    // Staircases and stair rails get their physical form (issue #17); their warnings name no line
    // (line 0): they are about the scene as a whole, found after every box was read.
    for warning in super::levels::resolve(&mut scene) {
        warnings.push(0, warning);
    }
    scene.description = Some(format!(
        "Imported from {}: {} objects, {} structures; {} door openings ({} open, {} closed, {} doorways){}; {} import warnings, {} boxes dropped.",
        format.describe(),
        scene.objects.len(),
        scene.structures.len(),
        doors.openings,
        doors.open,
        doors.closed,
        doors.doorways,
        if synthesised_walls {
            "; perimeter walls synthesised from the floor box"
        } else {
            ""
        },
        warnings.0.len(),
        dropped,
    ));
    Imported {
        scene,
        format,
        warnings: warnings.0,
        dropped,
    }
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
    /// The openings cut into it.
    cuts: Vec<Cut>,
}

/// An opening cut into a wall by a frame, door or doorway standing in it.
struct Cut {
    /// Start and end along the wall's axis, from its centre.
    from: f64,
    to: f64,
    /// Bottom and top of the box that made the cut: the wall stays below and above it (a sill, a
    /// header; on a wall two storeys high, the storey the opening is not in).
    bottom: f64,
    top: f64,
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
    /// The wall less its openings: full-height pieces between cuts, header pieces above them and
    /// sill pieces below them.
    fn pieces(mut self) -> Vec<Structure> {
        self.cuts.sort_by(|a, b| a.from.total_cmp(&b.from));
        let mut out = Vec::new();
        let mut s = -self.half_len_m;
        for c in &self.cuts {
            let c0 = c.from.max(-self.half_len_m);
            let c1 = c.to.min(self.half_len_m);
            if c0 - s > MIN_PIECE_M {
                out.push(self.piece(s, c0, self.z_min, self.z_max));
            }
            let from = c0.max(s);
            if c1 - from > MIN_PIECE_M && self.z_max - c.top > MIN_PIECE_M {
                out.push(self.piece(from, c1, c.top.max(self.z_min), self.z_max));
            }
            // A sill lower than the planner's obstacle height is fitting noise at a door's foot.
            if c1 - from > MIN_PIECE_M && c.bottom - self.z_min > FLOOR_TOP_MAX_M {
                out.push(self.piece(from, c1, self.z_min, c.bottom.min(self.z_max)));
            }
            s = s.max(c1);
        }
        if self.half_len_m - s > MIN_PIECE_M {
            out.push(self.piece(s, self.half_len_m, self.z_min, self.z_max));
        }
        out
    }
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
    fn class_colours_fall_back_to_generic() {
        assert_eq!(default_class_colour("Office_Chair"), Rgb(30, 30, 30));
        assert_eq!(default_class_colour("dining chair"), Rgb(130, 85, 50));
        assert_eq!(default_class_colour("sculpture"), GENERIC_COLOUR);
    }
}
