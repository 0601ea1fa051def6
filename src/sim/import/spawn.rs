//! Where the robot starts: `sim import --spawn origin|auto|X,Y[,YAW]`.
//!
//! The challenge spawns the robot at the map origin facing +x, which is also the default here. A
//! source that gives no spawn (a VLA-3D layout, whose origin may lie in a wall or outside the house)
//! can ask for [`SpawnChoice::Auto`]: a free point of the **lowest floor** with room to move,
//! chosen deterministically by [`auto_spawn`]:
//!
//! 1. the ground floor is the scene with only its lowest floor boxes ([`ground_floor_scene`]: Floor
//!    structures whose top is within [`GROUND_FLOOR_MAX_RISE_M`] of the lowest floor top; upper
//!    slabs are dropped, everything else kept, so upper-level things stay overhead as they are);
//! 2. its free area is split into connected components with the simulator's own traversable
//!    computation ([`traversable::compute`] seeded from every free point of a
//!    [`SPAWN_SEED_SPACING_M`] grid; the components are disjoint, so each is computed once);
//! 3. the spawn is the point of the largest component farthest from that component's edge (a
//!    chamfer distance transform on its grid), the first such in row-major order on a tie; yaw 0.
//!
//! The same [`SpawnReport`] is made for every choice: the area reachable from the spawn, the ground
//! floor's free area and its largest component, and whether the spawn is on free floor at all.

use std::collections::HashSet;
use std::str::FromStr;

use crate::geometry::{OrientedBox, Vec2};
use crate::sim::scene::{Scene, Spawn, StructureKind};
use crate::sim::traversable::{self, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M};

/// Floor boxes whose top is within this of the lowest floor top are the ground floor (ours: steps,
/// thresholds and sunken rooms within one storey differ by well under a metre; a storey is 2.2 m or
/// more).
pub const GROUND_FLOOR_MAX_RISE_M: f64 = 1.0;
/// Seed spacing of the component search (ours: a free pocket smaller than this is too small to
/// start in, and coarser seeds mean fewer traversable computations).
pub const SPAWN_SEED_SPACING_M: f64 = 0.5;

/// The component search gives up on a floor with more seeds than this (ours: a million seeds at
/// 0.5 m is a floor 500 m square, no home or office; the traversable grid refuses such a floor too).
pub const MAX_SPAWN_SEEDS: i64 = 1_000_000;

/// What `--spawn` asked for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SpawnChoice {
    /// The map origin facing +x, as in the challenge (the default).
    Origin,
    /// A free point of the ground floor, chosen by [`auto_spawn`].
    Auto,
    /// A given pose.
    At(Spawn),
}

impl FromStr for SpawnChoice {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.trim().to_ascii_lowercase().as_str() {
            "auto" => return Ok(Self::Auto),
            "origin" => return Ok(Self::Origin),
            _ => {}
        }
        let parts: Vec<&str> = s.split(',').map(str::trim).collect();
        if !(2..=3).contains(&parts.len()) {
            return Err(format!(
                "`{s}`: expected `auto`, `origin` or `X,Y[,YAW]` (metres, radians)"
            ));
        }
        let mut v = [0.0; 3];
        for (k, p) in parts.iter().enumerate() {
            v[k] = p
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("`{s}`: `{p}` is not a finite number"))?;
        }
        Ok(Self::At(Spawn {
            x: v[0],
            y: v[1],
            yaw_rad: v[2],
        }))
    }
}

/// What the spawn is and what room it has. Areas in square metres, at
/// [`TRAVERSABLE_RESOLUTION_M`] per point.
#[derive(Debug, Clone, PartialEq)]
pub struct SpawnReport {
    pub spawn: Spawn,
    pub chosen_automatically: bool,
    /// Whether it is the challenge's default, the map origin (`--spawn origin`, or no `--spawn`).
    pub origin_default: bool,
    /// The traversable area the simulator computes for the scene from this spawn.
    pub reachable_area_m2: f64,
    /// Free area of the ground floor, all components (pockets smaller than the seed grid missed).
    pub ground_free_area_m2: f64,
    /// The ground floor's largest free component.
    pub largest_component_area_m2: f64,
    /// Number of free components of the ground floor.
    pub components: usize,
    /// Whether the spawn's own grid point is traversable (else the simulator starts from the
    /// nearest free component).
    pub spawn_on_free_floor: bool,
    /// Whether the spawn lies in the ground floor's largest free component.
    pub in_largest_component: bool,
}

impl SpawnReport {
    /// One line for logs and the scene description.
    pub fn sentence(&self) -> String {
        format!(
            "spawn {} ({:.2}, {:.2}, yaw {:.2}){}: {:.1} m^2 reachable of {:.1} m^2 free ground floor in {} component(s), the largest {:.1} m^2",
            if self.chosen_automatically {
                "chosen automatically at"
            } else if self.origin_default {
                "at the challenge's default, the map origin"
            } else {
                "given at"
            },
            self.spawn.x,
            self.spawn.y,
            self.spawn.yaw_rad,
            if self.spawn_on_free_floor {
                ""
            } else {
                " (not on free floor)"
            },
            self.reachable_area_m2,
            self.ground_free_area_m2,
            self.components,
            self.largest_component_area_m2,
        )
    }
}

/// The scene with only its lowest floor boxes (see the module text). Without floor boxes, the scene.
pub fn ground_floor_scene(scene: &Scene) -> Scene {
    let lowest_top = scene
        .structures_of(StructureKind::Floor)
        .map(|f| f.bbox().z_max())
        .fold(f64::INFINITY, f64::min);
    let mut ground = scene.clone();
    if lowest_top.is_finite() {
        ground.structures.retain(|s| {
            s.kind != StructureKind::Floor
                || s.bbox().z_max() <= lowest_top + GROUND_FLOOR_MAX_RISE_M
        });
    }
    ground.traversable = None;
    ground
}

/// Grid key of a point at the traversable resolution.
fn key(p: Vec2) -> (i64, i64) {
    (
        (p.x / TRAVERSABLE_RESOLUTION_M).round() as i64,
        (p.y / TRAVERSABLE_RESOLUTION_M).round() as i64,
    )
}

/// The free components of a (ground floor) scene, largest first (ties: the one found first).
pub fn free_components(ground: &Scene) -> Vec<Vec<Vec2>> {
    let floors: Vec<OrientedBox> = ground
        .structures_of(StructureKind::Floor)
        .map(|s| s.bbox())
        .collect();
    let region: Vec<OrientedBox> = if floors.is_empty() {
        let walls: Vec<OrientedBox> = ground
            .structures_of(StructureKind::Wall)
            .map(|s| s.bbox())
            .collect();
        if walls.is_empty() {
            ground.objects.iter().map(|o| o.bbox()).collect()
        } else {
            walls
        }
    } else {
        floors.clone()
    };
    let (mut lo, mut hi) = (
        Vec2::new(f64::INFINITY, f64::INFINITY),
        Vec2::new(f64::NEG_INFINITY, f64::NEG_INFINITY),
    );
    for b in &region {
        for p in b.corners_xy() {
            lo = Vec2::new(lo.x.min(p.x), lo.y.min(p.y));
            hi = Vec2::new(hi.x.max(p.x), hi.y.max(p.y));
        }
    }
    if !lo.x.is_finite() {
        return Vec::new();
    }
    let obstacles = ground.obstacle_boxes();
    let step = SPAWN_SEED_SPACING_M;
    let mut covered: HashSet<(i64, i64)> = HashSet::new();
    let mut components = Vec::new();
    let mut probe = ground.clone();
    let (i0, i1) = ((lo.x / step).ceil() as i64, (hi.x / step).floor() as i64);
    let (j0, j1) = ((lo.y / step).ceil() as i64, (hi.y / step).floor() as i64);
    let seeds = (i1.saturating_sub(i0).saturating_add(1))
        .saturating_mul(j1.saturating_sub(j0).saturating_add(1));
    if seeds > MAX_SPAWN_SEEDS {
        tracing::warn!(
            seeds,
            "spawn search: the floor is too large to search ({MAX_SPAWN_SEEDS} seeds at most)"
        );
        return Vec::new();
    }
    for j in j0..=j1 {
        for i in i0..=i1 {
            let p = Vec2::new(i as f64 * step, j as f64 * step);
            if covered.contains(&key(p)) {
                continue;
            }
            let on_floor = floors.is_empty() || floors.iter().any(|f| f.distance_xy(p) == 0.0);
            let clear = obstacles
                .iter()
                .all(|b| b.distance_xy(p) > TRAVERSABLE_CLEARANCE_M);
            if !(on_floor && clear) {
                continue;
            }
            probe.spawn = Spawn {
                x: p.x,
                y: p.y,
                yaw_rad: 0.0,
            };
            let area =
                traversable::compute(&probe, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
            let points = traversable::points_xy(&area);
            // A seed the grid judged blocked yields its nearest component, perhaps one already found.
            if points.is_empty() || points.iter().any(|q| covered.contains(&key(*q))) {
                continue;
            }
            covered.extend(points.iter().map(|q| key(*q)));
            components.push(points);
        }
    }
    // Stable: equal sizes keep their discovery order.
    components.sort_by_key(|c| std::cmp::Reverse(c.len()));
    components
}

/// The point of a component farthest from its edge (8-neighbour chamfer distance on its grid), the
/// first in row-major order (y, then x) among equals.
pub fn deepest_point(component: &[Vec2]) -> Option<Vec2> {
    let keys: Vec<(i64, i64)> = component.iter().map(|p| key(*p)).collect();
    let (imin, imax) = keys
        .iter()
        .map(|k| k.0)
        .fold((i64::MAX, i64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    let (jmin, jmax) = keys
        .iter()
        .map(|k| k.1)
        .fold((i64::MAX, i64::MIN), |(a, b), x| (a.min(x), b.max(x)));
    if keys.is_empty() {
        return None;
    }
    // One cell of margin so the edge of the bounding box is outside.
    let nx = (imax - imin + 3) as usize;
    let ny = (jmax - jmin + 3) as usize;
    let idx = |i: i64, j: i64| (j - jmin + 1) as usize * nx + (i - imin + 1) as usize;
    let mut d = vec![0.0f64; nx * ny];
    for k in &keys {
        d[idx(k.0, k.1)] = f64::INFINITY;
    }
    let diag = std::f64::consts::SQRT_2;
    for y in 1..ny - 1 {
        for x in 1..nx - 1 {
            let c = y * nx + x;
            if d[c] > 0.0 {
                let m = (d[c - 1] + 1.0)
                    .min(d[c - nx] + 1.0)
                    .min(d[c - nx - 1] + diag)
                    .min(d[c - nx + 1] + diag);
                d[c] = d[c].min(m);
            }
        }
    }
    for y in (1..ny - 1).rev() {
        for x in (1..nx - 1).rev() {
            let c = y * nx + x;
            if d[c] > 0.0 {
                let m = (d[c + 1] + 1.0)
                    .min(d[c + nx] + 1.0)
                    .min(d[c + nx + 1] + diag)
                    .min(d[c + nx - 1] + diag);
                d[c] = d[c].min(m);
            }
        }
    }
    let mut best: Option<(f64, usize)> = None;
    for (c, &v) in d.iter().enumerate() {
        if v > 0.0 && best.is_none_or(|(b, _)| v > b) {
            best = Some((v, c));
        }
    }
    best.map(|(_, c)| {
        let (x, y) = ((c % nx) as i64, (c / nx) as i64);
        Vec2::new(
            (x - 1 + imin) as f64 * TRAVERSABLE_RESOLUTION_M,
            (y - 1 + jmin) as f64 * TRAVERSABLE_RESOLUTION_M,
        )
    })
}

/// The automatic spawn (see the module text); `None` when the ground floor has no free point.
pub fn auto_spawn(scene: &Scene) -> Option<Spawn> {
    let components = free_components(&ground_floor_scene(scene));
    let p = deepest_point(components.first()?)?;
    Some(Spawn {
        x: p.x,
        y: p.y,
        yaw_rad: 0.0,
    })
}

/// Set the scene's spawn as asked and report on it. `Err` when `Auto` finds no free ground floor, or
/// a given pose (`At`) is not on free floor. The origin (the challenge's default) is kept even when it
/// is not free, as the challenge keeps it; the report says so.
pub fn apply_spawn(scene: &mut Scene, choice: SpawnChoice) -> Result<SpawnReport, String> {
    let ground = ground_floor_scene(scene);
    let components = free_components(&ground);
    let (spawn, auto) = match choice {
        SpawnChoice::Origin => (Spawn::default(), false),
        SpawnChoice::At(s) => (s, false),
        SpawnChoice::Auto => {
            let p = components
                .first()
                .and_then(|c| deepest_point(c))
                .ok_or("--spawn auto: the ground floor has no free point")?;
            (
                Spawn {
                    x: p.x,
                    y: p.y,
                    yaw_rad: 0.0,
                },
                true,
            )
        }
    };
    scene.spawn = spawn;
    let area = traversable::compute(scene, TRAVERSABLE_CLEARANCE_M, TRAVERSABLE_RESOLUTION_M);
    let reachable = traversable::points_xy(&area);
    let k = key(Vec2::new(spawn.x, spawn.y));
    let cell = TRAVERSABLE_RESOLUTION_M * TRAVERSABLE_RESOLUTION_M;
    let report = SpawnReport {
        spawn,
        chosen_automatically: auto,
        origin_default: matches!(choice, SpawnChoice::Origin),
        reachable_area_m2: reachable.len() as f64 * cell,
        ground_free_area_m2: components.iter().map(Vec::len).sum::<usize>() as f64 * cell,
        largest_component_area_m2: components.first().map_or(0, Vec::len) as f64 * cell,
        components: components.len(),
        spawn_on_free_floor: reachable.iter().any(|p| key(*p) == k),
        in_largest_component: components
            .first()
            .is_some_and(|c| c.iter().any(|p| key(*p) == k)),
    };
    if matches!(choice, SpawnChoice::At(_)) && !report.spawn_on_free_floor {
        return Err(format!(
            "--spawn {:.2},{:.2}: not a free point of the floor (in or within {TRAVERSABLE_CLEARANCE_M} m of an obstacle, or off the floor); the nearest free area is elsewhere, try --spawn auto",
            spawn.x, spawn.y
        ));
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::scene::{Rgb, SceneObject, Structure};

    fn floor(cx: f64, cy: f64, l: f64, w: f64, top: f64) -> Structure {
        Structure {
            kind: StructureKind::Floor,
            centre: [cx, cy, top - 0.05],
            size: [l, w, 0.1],
            heading_rad: 0.0,
            synthesised: false,
        }
    }
    fn wall(cx: f64, cy: f64, l: f64, w: f64) -> Structure {
        Structure {
            kind: StructureKind::Wall,
            centre: [cx, cy, 1.35],
            size: [l, w, 2.7],
            heading_rad: 0.0,
            synthesised: false,
        }
    }

    #[test]
    fn choices_parse() {
        assert_eq!("auto".parse::<SpawnChoice>(), Ok(SpawnChoice::Auto));
        assert_eq!("Origin".parse::<SpawnChoice>(), Ok(SpawnChoice::Origin));
        assert_eq!(
            "1.5, -2".parse::<SpawnChoice>(),
            Ok(SpawnChoice::At(Spawn {
                x: 1.5,
                y: -2.0,
                yaw_rad: 0.0
            }))
        );
        assert!("1,2,3,4".parse::<SpawnChoice>().is_err());
        assert!(
            "1,nan"
                .parse::<SpawnChoice>()
                .unwrap_err()
                .contains("`nan`")
        );
    }

    #[test]
    fn auto_spawn_is_in_the_big_room_not_on_the_upper_slab() {
        // A 2 x 2 m closet (west) and a 4 x 4 m room (east), split by a wall; an upper slab, larger
        // still, over the closet must not count.
        let scene = Scene {
            name: "t".into(),
            description: None,
            spawn: Spawn::default(),
            objects: vec![SceneObject {
                id: 1,
                label: "table".into(),
                centre: [3.0, 0.0, 0.4],
                size: [0.6, 0.6, 0.8],
                heading_rad: 0.0,
                colour: Rgb(1, 2, 3),
                colour_name: None,
                attributes: Default::default(),
            }],
            structures: vec![
                floor(-1.0, 0.0, 2.0, 2.0, 0.0),
                floor(2.0, 0.0, 4.0, 4.0, 0.0),
                floor(-3.0, 0.0, 8.0, 8.0, 3.0),
                wall(0.0, 0.0, 0.1, 4.0),
            ],
            traversable: None,
        };
        let ground = ground_floor_scene(&scene);
        assert_eq!(ground.structures.len(), 3);
        let comps = free_components(&ground);
        assert_eq!(
            comps.len(),
            2,
            "{:?}",
            comps.iter().map(Vec::len).collect::<Vec<_>>()
        );
        let mut s = scene.clone();
        let r = apply_spawn(&mut s, SpawnChoice::Auto).unwrap();
        assert!(r.in_largest_component && r.spawn_on_free_floor, "{r:?}");
        assert!(s.spawn.x > 0.3, "{:?}", s.spawn);
        // Away from the table at (3, 0): the deepest point is not next to it.
        assert!(
            Vec2::new(s.spawn.x, s.spawn.y).distance(Vec2::new(3.0, 0.0)) > 0.8,
            "{:?}",
            s.spawn
        );
        assert_eq!(auto_spawn(&scene), Some(s.spawn), "deterministic");
        let mut o = scene.clone();
        let r = apply_spawn(&mut o, SpawnChoice::Origin).unwrap();
        assert!(!r.spawn_on_free_floor, "the origin is in the wall: {r:?}");
    }
}
