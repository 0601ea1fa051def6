//! Top-down maps of a scene, for people: obstacle boxes filled in their colour, non-obstacles (floor
//! items such as rugs, overhead things such as ceiling lamps) outlined, structure in dark grey, a
//! 1 m grid, the traversable area as light dots, the spawn arrow, object ids in a 3x5 pixel font,
//! optionally map points (a lidar scan) as dots,
//! and optionally a trajectory with waypoint and rest-pose markers.
//!
//! The map frame is drawn with +x to the right and +y up. [`draw`] is the library entry point;
//! `sim topdown --scene S --out map.png [--trajectory t.json]` is the command line. A trajectory
//! file is a JSON array of `[x, y]`, `[x, y, yaw]` or `[t, x, y, yaw]` rows (or `{"x", "y"}`
//! objects), or an object whose `"trajectory"` field holds one, with optional `"waypoints"` and
//! `"rest_poses"` arrays in the same row forms.

use std::path::{Path, PathBuf};

use anyhow::Context;
use image::{Rgb as Px, RgbImage};
use serde_json::Value;

use crate::geometry::{OrientedBox, Vec2};

use super::scene::{ObjectForm, Rgb, Scene, StructureKind};

/// The traversable area's clearance from obstacles when the scene has none of its own (the local
/// planner's 0.34 m corridor radius at path scale 0.75, cmu-platform.md 2.2).
pub const TRAVERSABLE_CLEARANCE_M: f64 = 0.34;
/// Grid step of the computed traversable area, metres.
pub const TRAVERSABLE_RESOLUTION_M: f64 = 0.05;
/// Default scale.
pub const DEFAULT_PX_PER_M: f64 = 40.0;
/// Longest image side; larger scenes are drawn at a smaller scale.
pub const MAX_SIDE_PX: u32 = 6000;
/// Empty border around the scene, metres.
const MARGIN_M: f64 = 0.5;

const BACKGROUND: Px<u8> = Px([250, 250, 250]);
const GRID: Px<u8> = Px([228, 228, 228]);
const AXIS: Px<u8> = Px([200, 200, 200]);
const STRUCTURE: Px<u8> = Px([70, 70, 70]);
const STRUCTURE_OUTLINE: Px<u8> = Px([120, 120, 120]);
const TRAVERSABLE: Px<u8> = Px([160, 215, 160]);
const SPAWN: Px<u8> = Px([220, 0, 0]);
const TRAJECTORY: Px<u8> = Px([0, 90, 255]);
const WAYPOINT: Px<u8> = Px([255, 140, 0]);
const REST_POSE: Px<u8> = Px([200, 0, 200]);
const POINT: Px<u8> = Px([230, 0, 90]);
const REFERENCE: Px<u8> = Px([0, 160, 70]);
const KEEP_OUT: Px<u8> = Px([215, 30, 30]);
const DESTINATION: Px<u8> = Px([0, 130, 60]);

/// What to draw over the scene.
#[derive(Debug, Clone)]
pub struct TopdownOverlay {
    /// Pixels per metre (before the [`MAX_SIDE_PX`] cap).
    pub px_per_m: f64,
    /// Traversable points to dot; `None`: the scene's own, else computed with
    /// [`TRAVERSABLE_CLEARANCE_M`] and [`TRAVERSABLE_RESOLUTION_M`].
    pub traversable: Option<Vec<Vec2>>,
    /// A polyline, map frame.
    pub trajectory: Vec<Vec2>,
    /// Requested waypoints (crosses).
    pub waypoints: Vec<Vec2>,
    /// Where the robot came to rest (rings).
    pub rest_poses: Vec<Vec2>,
    /// Lidar returns or other map points to dot over the boxes (e.g. a registered scan).
    pub points: Vec<Vec2>,
    /// Draw object ids in a tiny digit font.
    pub show_ids: bool,
    /// Boxes to outline over everything (an answer, a belief), each with its colour.
    pub highlights: Vec<(OrientedBox, [u8; 3])>,
    /// A reference path (e.g. an evaluation question's), drawn under the trajectory.
    pub reference_path: Vec<Vec2>,
    /// Closed polygons the robot must stay out of (keep-outs), outlined.
    pub keep_outs: Vec<Vec<Vec2>>,
    /// Destinations (diamonds).
    pub destinations: Vec<Vec2>,
}

impl Default for TopdownOverlay {
    fn default() -> Self {
        Self {
            px_per_m: DEFAULT_PX_PER_M,
            traversable: None,
            trajectory: Vec::new(),
            waypoints: Vec::new(),
            rest_poses: Vec::new(),
            points: Vec::new(),
            show_ids: true,
            highlights: Vec::new(),
            reference_path: Vec::new(),
            keep_outs: Vec::new(),
            destinations: Vec::new(),
        }
    }
}

/// The pixel frame of a map: the map rectangle `[x0, x0 + w] x [y1 - h, y1]` at `scale` px/m.
#[derive(Debug, Clone, Copy)]
struct Frame {
    x0_m: f64,
    y1_m: f64,
    px_per_m: f64,
}

impl Frame {
    /// Continuous pixel coordinates of a map point (+y up in the map is up in the image).
    fn px(&self, p: Vec2) -> (f64, f64) {
        (
            (p.x - self.x0_m) * self.px_per_m,
            (self.y1_m - p.y) * self.px_per_m,
        )
    }
    /// Map point at the centre of pixel (c, r).
    fn map(&self, c: u32, r: u32) -> Vec2 {
        Vec2::new(
            self.x0_m + (c as f64 + 0.5) / self.px_per_m,
            self.y1_m - (r as f64 + 0.5) / self.px_per_m,
        )
    }
}

fn px(c: Rgb) -> Px<u8> {
    Px([c.0, c.1, c.2])
}

/// A darker shade for outlines of filled boxes.
fn darker(c: Px<u8>) -> Px<u8> {
    Px(c.0.map(|v| (v as f64 * 0.55) as u8))
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Px<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// A line of `width_px` pixels (square brush), by dense sampling.
fn line(img: &mut RgbImage, a: (f64, f64), b: (f64, f64), width_px: i64, c: Px<u8>) {
    let steps = ((b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil() as i64).max(1);
    let lo = -(width_px - 1) / 2;
    let hi = lo + width_px - 1;
    for k in 0..=steps {
        let f = k as f64 / steps as f64;
        let (x, y) = (a.0 + (b.0 - a.0) * f, a.1 + (b.1 - a.1) * f);
        let (x, y) = (x.floor() as i64, y.floor() as i64);
        for dy in lo..=hi {
            for dx in lo..=hi {
                put(img, x + dx, y + dy, c);
            }
        }
    }
}

fn fill_box(img: &mut RgbImage, f: &Frame, b: &OrientedBox, c: Px<u8>) {
    let pts = b.corners_xy().map(|p| f.px(p));
    let (xmin, xmax) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |m, p| (m.0.min(p.0), m.1.max(p.0)));
    let (ymin, ymax) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |m, p| (m.0.min(p.1), m.1.max(p.1)));
    let (w, h) = (img.width() as i64, img.height() as i64);
    let (c0, c1) = (
        (xmin.floor() as i64).max(0),
        (xmax.ceil() as i64).min(w - 1),
    );
    let (r0, r1) = (
        (ymin.floor() as i64).max(0),
        (ymax.ceil() as i64).min(h - 1),
    );
    for r in r0..=r1 {
        for col in c0..=c1 {
            if b.contains_xy(f.map(col as u32, r as u32)) {
                img.put_pixel(col as u32, r as u32, c);
            }
        }
    }
}

fn outline_box(img: &mut RgbImage, f: &Frame, b: &OrientedBox, width_px: i64, c: Px<u8>) {
    let pts = b.corners_xy().map(|p| f.px(p));
    for i in 0..4 {
        line(img, pts[i], pts[(i + 1) % 4], width_px, c);
    }
}

fn disc(img: &mut RgbImage, centre: (f64, f64), radius_px: f64, c: Px<u8>) {
    let r = radius_px.ceil() as i64;
    let (cx, cy) = (centre.0.floor() as i64, centre.1.floor() as i64);
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= radius_px * radius_px {
                put(img, cx + dx, cy + dy, c);
            }
        }
    }
}

fn ring(img: &mut RgbImage, centre: (f64, f64), radius_px: f64, c: Px<u8>) {
    let n = (radius_px * 8.0).ceil().max(12.0) as usize;
    for k in 0..n {
        let (a0, a1) = (
            std::f64::consts::TAU * k as f64 / n as f64,
            std::f64::consts::TAU * (k + 1) as f64 / n as f64,
        );
        line(
            img,
            (
                centre.0 + radius_px * a0.cos(),
                centre.1 + radius_px * a0.sin(),
            ),
            (
                centre.0 + radius_px * a1.cos(),
                centre.1 + radius_px * a1.sin(),
            ),
            2,
            c,
        );
    }
}

/// 3x5 digits, one row per `u8` (bit 2 = left column).
const DIGITS: [[u8; 5]; 10] = [
    [7, 5, 5, 5, 7],
    [2, 6, 2, 2, 7],
    [7, 1, 7, 4, 7],
    [7, 1, 7, 1, 7],
    [5, 5, 7, 1, 1],
    [7, 4, 7, 1, 7],
    [7, 4, 7, 5, 7],
    [7, 1, 1, 1, 1],
    [7, 5, 7, 5, 7],
    [7, 5, 7, 1, 7],
];

/// Width and height in pixels of the label of `n`, backing included.
fn label_size(n: u32, scale: i64) -> (i64, i64) {
    let digits = n.to_string().len() as i64;
    (4 * scale * digits - scale + 2, 5 * scale + 2)
}

/// Draw `n` with its backing's top-left corner at `(x, y)`, `scale` px per font pixel.
fn number(img: &mut RgbImage, x: i64, y: i64, n: u32, scale: i64, ink: Px<u8>, paper: Px<u8>) {
    let text = n.to_string();
    let glyph_w = 4 * scale; // 3 columns + 1 gap
    let (w, h) = label_size(n, scale);
    for dy in 0..h {
        for dx in 0..w {
            put(img, x + dx, y + dy, paper);
        }
    }
    let (x0, y0) = (x + 1, y + 1);
    for (k, ch) in text.bytes().enumerate() {
        let glyph = DIGITS[(ch - b'0') as usize];
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    for sy in 0..scale {
                        for sx in 0..scale {
                            put(
                                img,
                                x0 + k as i64 * glyph_w + col * scale + sx,
                                y0 + row as i64 * scale + sy,
                                ink,
                            );
                        }
                    }
                }
            }
        }
    }
}

/// The map rectangle that holds the scene, its traversable area and the overlay.
fn extent(scene: &Scene, overlay: &TopdownOverlay, traversable: &[Vec2]) -> (Vec2, Vec2) {
    let mut lo = Vec2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    let mut add = |p: Vec2| {
        if p.x.is_finite() && p.y.is_finite() {
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
    };
    let boxes = scene
        .objects
        .iter()
        .map(|o| o.bbox())
        .chain(scene.structures.iter().map(|s| s.bbox()));
    for b in boxes {
        b.corners_xy().into_iter().for_each(&mut add);
    }
    add(Vec2::new(scene.spawn.x, scene.spawn.y));
    for p in traversable
        .iter()
        .chain(&overlay.trajectory)
        .chain(&overlay.waypoints)
        .chain(&overlay.rest_poses)
        .chain(&overlay.reference_path)
        .chain(&overlay.destinations)
        .chain(overlay.keep_outs.iter().flatten())
    {
        add(*p);
    }
    if !lo.x.is_finite() {
        return (Vec2::new(-1.0, -1.0), Vec2::new(1.0, 1.0));
    }
    (lo, hi)
}

/// Draw the top-down map of `scene` with `overlay`.
pub fn draw(scene: &Scene, overlay: &TopdownOverlay) -> RgbImage {
    let traversable: Vec<Vec2> = match (&overlay.traversable, &scene.traversable) {
        (Some(t), _) => t.clone(),
        (None, Some(t)) => t.iter().map(|p| Vec2::new(p[0], p[1])).collect(),
        (None, None) => {
            super::traversable::compute(scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M)
                .points
                .iter()
                .map(|p| Vec2::new(p.x as f64, p.y as f64))
                .collect()
        }
    };
    let (lo, hi) = extent(scene, overlay, &traversable);
    let (w_m, h_m) = (hi.x - lo.x + 2.0 * MARGIN_M, hi.y - lo.y + 2.0 * MARGIN_M);
    let requested = if overlay.px_per_m.is_finite() && overlay.px_per_m > 0.0 {
        overlay.px_per_m
    } else {
        DEFAULT_PX_PER_M
    };
    let px_per_m = requested.min(MAX_SIDE_PX as f64 / w_m.max(h_m));
    let frame = Frame {
        x0_m: lo.x - MARGIN_M,
        y1_m: hi.y + MARGIN_M,
        px_per_m,
    };
    let (w, h) = (
        ((w_m * px_per_m - 1e-9).ceil() as u32).max(1),
        ((h_m * px_per_m - 1e-9).ceil() as u32).max(1),
    );
    let mut img = RgbImage::from_pixel(w, h, BACKGROUND);

    // 1 m grid, axes through the origin slightly darker.
    let (gx0, gx1) = (frame.x0_m.ceil() as i64, (frame.x0_m + w_m).floor() as i64);
    let (gy0, gy1) = ((frame.y1_m - h_m).ceil() as i64, frame.y1_m.floor() as i64);
    for gx in gx0..=gx1 {
        let (x, _) = frame.px(Vec2::new(gx as f64, 0.0));
        let c = if gx == 0 { AXIS } else { GRID };
        line(&mut img, (x, 0.0), (x, h as f64), 1, c);
    }
    for gy in gy0..=gy1 {
        let (_, y) = frame.px(Vec2::new(0.0, gy as f64));
        let c = if gy == 0 { AXIS } else { GRID };
        line(&mut img, (0.0, y), (w as f64, y), 1, c);
    }

    for p in &traversable {
        let (x, y) = frame.px(*p);
        put(&mut img, x.floor() as i64, y.floor() as i64, TRAVERSABLE);
    }

    // Structure: obstacles (walls, jambs, door leaves) filled; overhead parts (lintels) and the
    // floor or ceiling slabs not drawn over the room, lintels outlined.
    for s in &scene.structures {
        match s.kind {
            StructureKind::Floor | StructureKind::Ceiling => {}
            _ if s.is_obstacle() => fill_box(&mut img, &frame, &s.bbox(), STRUCTURE),
            _ => outline_box(&mut img, &frame, &s.bbox(), 1, STRUCTURE_OUTLINE),
        }
    }

    // Obstacle parts filled, lowest top first, so what stands on a table is drawn over it (as
    // seen from above); an object whose box is only partly solid (the low steps of a flight) also
    // gets its whole box outlined; then non-obstacles (overhead, upper floors) outlined on top.
    let mut obstacles: Vec<_> = scene
        .objects
        .iter()
        .flat_map(|o| o.obstacle_parts().into_iter().map(move |b| (o, b)))
        .collect();
    obstacles.sort_by(|a, b| a.1.z_max().total_cmp(&b.1.z_max()));
    for (o, b) in &obstacles {
        fill_box(&mut img, &frame, b, px(o.colour));
        outline_box(&mut img, &frame, b, 1, darker(px(o.colour)));
    }
    for o in &scene.objects {
        if !o.is_obstacle() {
            outline_box(&mut img, &frame, &o.bbox(), 2, px(o.colour));
        } else if o.form() != ObjectForm::Solid {
            outline_box(&mut img, &frame, &o.bbox(), 1, darker(px(o.colour)));
        }
    }

    // Spawn arrow: 0.5 m long along the spawn yaw.
    let spawn = Vec2::new(scene.spawn.x, scene.spawn.y);
    let dir = Vec2::new(scene.spawn.yaw_rad.cos(), scene.spawn.yaw_rad.sin());
    let tip = spawn + dir * 0.5;
    let barb = 0.15;
    disc(&mut img, frame.px(spawn), 0.08 * px_per_m, SPAWN);
    line(&mut img, frame.px(spawn), frame.px(tip), 3, SPAWN);
    for side in [1.0, -1.0] {
        let b = tip - dir * barb + dir.perp() * (barb * 0.6 * side);
        line(&mut img, frame.px(tip), frame.px(b), 3, SPAWN);
    }

    for p in &overlay.points {
        let (x, y) = frame.px(*p);
        put(&mut img, x.floor() as i64, y.floor() as i64, POINT);
    }

    // Keep-outs and the reference path under the trajectory.
    for poly in &overlay.keep_outs {
        for i in 0..poly.len() {
            let (a, b) = (poly[i], poly[(i + 1) % poly.len()]);
            line(&mut img, frame.px(a), frame.px(b), 2, KEEP_OUT);
        }
    }
    for seg in overlay.reference_path.windows(2) {
        line(&mut img, frame.px(seg[0]), frame.px(seg[1]), 4, REFERENCE);
    }

    // Trajectory, then markers on top.
    for seg in overlay.trajectory.windows(2) {
        line(&mut img, frame.px(seg[0]), frame.px(seg[1]), 2, TRAJECTORY);
    }
    if let (Some(first), Some(last)) = (overlay.trajectory.first(), overlay.trajectory.last()) {
        disc(&mut img, frame.px(*first), 4.0, TRAJECTORY);
        ring(&mut img, frame.px(*last), 6.0, TRAJECTORY);
    }
    for p in &overlay.waypoints {
        let (x, y) = frame.px(*p);
        line(
            &mut img,
            (x - 6.0, y - 6.0),
            (x + 6.0, y + 6.0),
            3,
            WAYPOINT,
        );
        line(
            &mut img,
            (x - 6.0, y + 6.0),
            (x + 6.0, y - 6.0),
            3,
            WAYPOINT,
        );
    }
    for p in &overlay.rest_poses {
        ring(&mut img, frame.px(*p), 7.0, REST_POSE);
    }
    for (b, c) in &overlay.highlights {
        outline_box(&mut img, &frame, b, 3, Px(*c));
    }
    for p in &overlay.destinations {
        let (x, y) = frame.px(*p);
        let d = 9.0;
        let corners = [(x, y - d), (x + d, y), (x, y + d), (x - d, y)];
        for i in 0..4 {
            line(&mut img, corners[i], corners[(i + 1) % 4], 3, DESTINATION);
        }
    }

    if overlay.show_ids {
        let scale = if px_per_m >= 30.0 { 2 } else { 1 };
        // Labels centred on their objects; one that would cover an earlier label (an item on a
        // table) moves below it.
        let mut placed: Vec<(i64, i64, i64, i64)> = Vec::new();
        for o in &scene.objects {
            let (cx, cy) = frame.px(o.bbox().centre.xy());
            let (w, h) = label_size(o.id, scale);
            let (x, mut y) = (cx.floor() as i64 - w / 2, cy.floor() as i64 - h / 2);
            let overlaps = |y: i64, placed: &[(i64, i64, i64, i64)]| {
                placed
                    .iter()
                    .any(|&(px, py, pw, ph)| x < px + pw && px < x + w && y < py + ph && py < y + h)
            };
            for _ in 0..4 {
                if !overlaps(y, &placed) {
                    break;
                }
                y += h + 1;
            }
            placed.push((x, y, w, h));
            let lum = 0.3 * o.colour.0 as f64 + 0.59 * o.colour.1 as f64 + 0.11 * o.colour.2 as f64;
            let ink = if lum > 110.0 {
                Px([0, 0, 0])
            } else {
                Px([255, 255, 255])
            };
            number(&mut img, x, y, o.id, scale, ink, px(o.colour));
        }
    }
    img
}

/// Why a trajectory file could not be read.
#[derive(Debug, thiserror::Error)]
pub enum TrajectoryError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not JSON: {source}")]
    Json {
        path: String,
        source: serde_json::Error,
    },
    #[error("{path}: {message}")]
    Shape { path: String, message: String },
}

/// Trajectory, waypoints and rest poses from a trajectory file's JSON.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TrajectoryFile {
    pub trajectory: Vec<Vec2>,
    pub waypoints: Vec<Vec2>,
    pub rest_poses: Vec<Vec2>,
}

/// One row: `[x, y]`, `[x, y, yaw]`, `[t, x, y, yaw]` or an object with numeric `x` and `y`.
fn row_xy(v: &Value) -> Result<Vec2, String> {
    let num = |v: &Value| v.as_f64().filter(|f| f.is_finite());
    let xy = match v {
        Value::Array(a) => match a.len() {
            2 | 3 => num(&a[0]).zip(num(&a[1])),
            4 => num(&a[1]).zip(num(&a[2])),
            n => {
                return Err(format!(
                    "a row of {n} numbers (expected [x, y], [x, y, yaw] or [t, x, y, yaw])"
                ));
            }
        },
        Value::Object(o) => o.get("x").and_then(num).zip(o.get("y").and_then(num)),
        _ => None,
    };
    xy.map(|(x, y)| Vec2::new(x, y))
        .ok_or_else(|| format!("row {v} has no finite x and y"))
}

fn rows(v: &Value, field: &str) -> Result<Vec<Vec2>, String> {
    let Value::Array(a) = v else {
        return Err(format!("{field}: expected an array of rows"));
    };
    a.iter()
        .enumerate()
        .map(|(i, r)| row_xy(r).map_err(|e| format!("{field}[{i}]: {e}")))
        .collect()
}

/// Parse a trajectory document (see the module doc for the accepted forms).
pub fn parse_trajectory(doc: &Value) -> Result<TrajectoryFile, String> {
    match doc {
        Value::Array(_) => Ok(TrajectoryFile {
            trajectory: rows(doc, "trajectory")?,
            ..Default::default()
        }),
        Value::Object(o) => {
            let get = |k: &str| -> Result<Vec<Vec2>, String> {
                o.get(k).map_or(Ok(Vec::new()), |v| rows(v, k))
            };
            let file = TrajectoryFile {
                trajectory: get("trajectory")?,
                waypoints: get("waypoints")?,
                rest_poses: get("rest_poses")?,
            };
            if !o.contains_key("trajectory")
                && !o.contains_key("waypoints")
                && !o.contains_key("rest_poses")
            {
                return Err("expected an array of rows or an object with \"trajectory\"".into());
            }
            Ok(file)
        }
        _ => Err("expected an array of rows or an object with \"trajectory\"".into()),
    }
}

/// Read and parse a trajectory file.
pub fn load_trajectory(path: &Path) -> Result<TrajectoryFile, TrajectoryError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| TrajectoryError::Io {
        path: name.clone(),
        source,
    })?;
    let doc: Value = serde_json::from_str(&text).map_err(|source| TrajectoryError::Json {
        path: name.clone(),
        source,
    })?;
    parse_trajectory(&doc).map_err(|message| TrajectoryError::Shape {
        path: name,
        message,
    })
}

/// Arguments of `sim topdown`.
#[derive(clap::Args, Debug)]
pub struct TopdownArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: PathBuf,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
    /// Trajectory JSON to draw over the map.
    #[arg(long)]
    pub trajectory: Option<PathBuf>,
    /// Pixels per metre.
    #[arg(long, default_value_t = DEFAULT_PX_PER_M)]
    pub px_per_m: f64,
    /// Leave out the object id labels.
    #[arg(long)]
    pub no_ids: bool,
}

pub fn run(args: &TopdownArgs) -> anyhow::Result<()> {
    let track = match &args.trajectory {
        Some(p) => load_trajectory(p)?,
        None => TrajectoryFile::default(),
    };
    let scene = super::scene_io::load_scene(&args.scene)?;
    let overlay = TopdownOverlay {
        px_per_m: args.px_per_m,
        trajectory: track.trajectory,
        waypoints: track.waypoints,
        rest_poses: track.rest_poses,
        show_ids: !args.no_ids,
        ..Default::default()
    };
    let img = draw(&scene, &overlay);
    img.save_with_format(&args.out, image::ImageFormat::Png)
        .with_context(|| format!("writing {}", args.out.display()))?;
    tracing::info!(
        scene = %scene.name,
        width = img.width(),
        height = img.height(),
        out = %args.out.display(),
        "drew top-down map"
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;
    use crate::sim::render::demo::{empty, furnished, object};

    #[test]
    fn trajectory_rows_in_every_accepted_form() {
        let a = parse_trajectory(&json!([[0.0, 1.0], [2.0, 3.0, 0.5], [9.0, 4.0, 5.0, 0.1]]));
        assert_eq!(
            a.map(|f| f.trajectory),
            Ok(vec![
                Vec2::new(0.0, 1.0),
                Vec2::new(2.0, 3.0),
                Vec2::new(4.0, 5.0)
            ])
        );
        let b = parse_trajectory(&json!({
            "trajectory": [[0.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]],
            "waypoints": [{"x": 2.0, "y": -1.0, "theta": 0.0}],
            "rest_poses": [[1.5, 0.2, 0.0]],
            "other": 3
        }))
        .unwrap_or_default();
        assert_eq!(b.trajectory, vec![Vec2::new(0.0, 0.0), Vec2::new(1.0, 0.0)]);
        assert_eq!(b.waypoints, vec![Vec2::new(2.0, -1.0)]);
        assert_eq!(b.rest_poses, vec![Vec2::new(1.5, 0.2)]);
        assert!(parse_trajectory(&json!([[1.0]])).is_err());
        assert!(parse_trajectory(&json!([["a", "b"]])).is_err());
        assert!(parse_trajectory(&json!({"path": []})).is_err());
        assert!(parse_trajectory(&json!(3)).is_err());
    }

    #[test]
    fn boxes_land_where_the_map_frame_says() {
        let mut scene = empty("two");
        // A red obstacle at +x, +y and an outlined rug (floor item) at -x.
        scene.objects.push(object(
            1,
            "cabinet",
            [2.0, 1.0, 0.5],
            [1.0, 0.5, 1.0],
            0.0,
            Rgb(200, 30, 30),
        ));
        scene.objects.push(object(
            2,
            "rug",
            [-2.0, -1.0, 0.01],
            [1.0, 1.0, 0.02],
            0.0,
            Rgb(40, 80, 200),
        ));
        let overlay = TopdownOverlay {
            px_per_m: 20.0,
            show_ids: false,
            traversable: Some(Vec::new()),
            trajectory: vec![Vec2::new(0.0, 0.0), Vec2::new(0.0, -1.0)],
            ..Default::default()
        };
        let img = draw(&scene, &overlay);
        // Extent x -2.5..2.5, y -1.5..1.25, plus 0.5 m margin: 6 x 3.75 m at 20 px/m.
        assert_eq!((img.width(), img.height()), (120, 75));
        let at = |x: f64, y: f64| {
            let (c, r) = (((x + 3.0) * 20.0) as u32, ((1.75 - y) * 20.0) as u32);
            *img.get_pixel(c, r)
        };
        assert_eq!(at(2.0, 1.0), Px([200, 30, 30]));
        // The rug is outlined, not filled.
        assert_ne!(at(-2.0, -1.0), Px([40, 80, 200]));
        assert_eq!(at(-2.49, -1.0), Px([40, 80, 200]));
        // The trajectory passes through (0, -0.5).
        assert_eq!(at(0.0, -0.5), TRAJECTORY);
    }

    #[test]
    fn the_reference_path_keep_outs_and_destinations_are_drawn() {
        let scene = empty("eval");
        let overlay = TopdownOverlay {
            px_per_m: 20.0,
            show_ids: false,
            traversable: Some(Vec::new()),
            reference_path: vec![Vec2::new(-2.0, 1.0), Vec2::new(2.0, 1.0)],
            keep_outs: vec![vec![
                Vec2::new(-1.0, -1.0),
                Vec2::new(1.0, -1.0),
                Vec2::new(1.0, -2.0),
                Vec2::new(-1.0, -2.0),
            ]],
            destinations: vec![Vec2::new(2.0, -2.0)],
            ..Default::default()
        };
        let img = draw(&scene, &overlay);
        // Extent x -2..2, y -2..1 (the spawn at 0, 0 inside), 0.5 m margin: 5 x 4 m at 20 px/m.
        assert_eq!((img.width(), img.height()), (100, 80));
        let at = |x: f64, y: f64| {
            let (c, r) = (((x + 2.5) * 20.0) as u32, ((1.5 - y) * 20.0) as u32);
            *img.get_pixel(c, r)
        };
        assert_eq!(at(0.5, 1.0), REFERENCE);
        assert_eq!(at(0.0, -1.0), KEEP_OUT, "the keep-out's edge");
        assert_eq!(at(0.5, -1.5), BACKGROUND, "outlined, not filled");
        // The diamond's right corner, 9 px east of the destination.
        let (c, r) = (((2.0 + 2.5) * 20.0) as u32 + 8, ((1.5 + 2.0) * 20.0) as u32);
        assert_eq!(*img.get_pixel(c, r), DESTINATION);
    }

    /// Writes `target/render-demo/topdown.png` for a person to look at.
    #[test]
    #[ignore]
    fn write_demo_map() {
        let scene = furnished(120, 3);
        let overlay = TopdownOverlay {
            trajectory: vec![
                Vec2::new(0.0, 0.0),
                Vec2::new(1.5, 0.3),
                Vec2::new(3.0, -1.0),
                Vec2::new(4.0, -1.2),
            ],
            waypoints: vec![Vec2::new(4.2, -1.0)],
            rest_poses: vec![Vec2::new(4.0, -1.2)],
            points: crate::sim::lidar::Lidar::new(Default::default(), 1)
                .sweep(&scene, &crate::geometry::Pose::new(0.0, 0.0, 0.75, 0.0), 0)
                .points
                .iter()
                // Returns in the band the terrain map keeps: not floor, not ceiling.
                .filter(|p| p.z > 0.05 && p.z < 1.25)
                .map(|p| Vec2::new(p.x as f64, p.y as f64))
                .collect(),
            ..Default::default()
        };
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/render-demo");
        std::fs::create_dir_all(&dir).unwrap_or_default();
        if let Err(e) = draw(&scene, &overlay).save(dir.join("topdown.png")) {
            panic!("{e}");
        }
    }
}
