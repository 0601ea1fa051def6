//! Door frames in pieces. Scanned layouts (HM3D, VLA-3D) label each part of a frame `door frame`:
//! two posts (the jambs) and a flat header across their tops, three boxes a frame. Taken one by one,
//! a post is a "frame" 0.15 m long whose axis may cross the wall, and a door is matched to whichever
//! piece is nearest. [`join_frame_pieces`] makes each frame one box again, before any door is
//! matched or any wall is cut:
//!
//! 1. pieces whose boxes touch (footprint gap and vertical gap both at most
//!    [`FRAME_PIECE_MAX_GAP_M`]) are one frame;
//! 2. two posts left alone (tall and short: at most [`FRAME_POST_MAX_LEN_M`] long, at least
//!    [`FRAME_POST_MIN_HEIGHT_M`] tall, standing at overlapping heights) whose centres are a door's
//!    width apart ([`FRAME_POST_PAIR_MIN_M`]..[`FRAME_POST_PAIR_MAX_M`]) are the two jambs of one
//!    header-less frame, nearest pairs first;
//! 3. a joined frame's axis is the longest piece's long axis, or for two posts the line through their
//!    centres; its box is the pieces' extent along and across that axis.
//!
//! A frame of one piece is left as it is. Each join is a warning naming the lines.

use crate::geometry::{OrientedBox, Vec2, Vec3, footprint_gap_m};

use super::list::{ListBox, Warnings};

/// Pieces at most this far apart (horizontally and vertically) belong to one frame (ours: the pieces
/// of a scanned frame touch; a few centimetres of fitting slack).
pub const FRAME_PIECE_MAX_GAP_M: f64 = 0.1;
/// A post is at most this long horizontally (ours: a jamb is 0.05-0.2 m across; a whole frame is a
/// door's width, 0.7 m or more) ...
pub const FRAME_POST_MAX_LEN_M: f64 = 0.35;
/// ... and at least this tall (ours: a jamb runs a door's height, about 2 m; a header is flat).
pub const FRAME_POST_MIN_HEIGHT_M: f64 = 1.5;
/// Two posts a door's width apart are one frame: the narrowest interior door (0.5 m, ours) ...
pub const FRAME_POST_PAIR_MIN_M: f64 = 0.5;
/// ... to a wide double door (2 m, ours).
pub const FRAME_POST_PAIR_MAX_M: f64 = 2.0;

fn obb(b: &ListBox) -> OrientedBox {
    OrientedBox::new(
        Vec3::new(b.centre[0], b.centre[1], b.centre[2]),
        Vec3::new(b.size[0], b.size[1], b.size[2]),
        b.heading_rad,
    )
}

fn vertical_gap_m(a: &ListBox, b: &ListBox) -> f64 {
    (a.z_min().max(b.z_min()) - a.z_max().min(b.z_max())).max(0.0)
}

fn is_post(b: &ListBox) -> bool {
    b.size[0].max(b.size[1]) <= FRAME_POST_MAX_LEN_M && b.size[2] >= FRAME_POST_MIN_HEIGHT_M
}

fn find(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// The frames of a list, each frame one box (see the module text). Output order follows the first
/// line of each frame.
pub fn join_frame_pieces(pieces: &[ListBox], warnings: &mut Warnings) -> Vec<ListBox> {
    let n = pieces.len();
    let mut parent: Vec<usize> = (0..n).collect();
    let boxes: Vec<OrientedBox> = pieces.iter().map(obb).collect();
    for i in 0..n {
        for j in i + 1..n {
            if vertical_gap_m(&pieces[i], &pieces[j]) <= FRAME_PIECE_MAX_GAP_M
                && footprint_gap_m(&boxes[i], &boxes[j]) <= FRAME_PIECE_MAX_GAP_M
            {
                let (a, b) = (find(&mut parent, i), find(&mut parent, j));
                parent[a.max(b)] = a.min(b);
            }
        }
    }
    let mut size = vec![0usize; n];
    for i in 0..n {
        size[find(&mut parent, i)] += 1;
    }
    // Lone posts, paired nearest first (ties by line order, so the result is deterministic).
    let lone: Vec<usize> = (0..n)
        .filter(|&i| size[find(&mut parent, i)] == 1 && is_post(&pieces[i]))
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (a, &i) in lone.iter().enumerate() {
        for &j in &lone[a + 1..] {
            let d = pieces[i].xy().distance(pieces[j].xy());
            let overlap =
                pieces[i].z_max().min(pieces[j].z_max()) - pieces[i].z_min().max(pieces[j].z_min());
            if (FRAME_POST_PAIR_MIN_M..=FRAME_POST_PAIR_MAX_M).contains(&d) && overlap > 0.0 {
                pairs.push((d, i, j));
            }
        }
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0).then((a.1, a.2).cmp(&(b.1, b.2))));
    let mut paired = vec![false; n];
    for (_, i, j) in pairs {
        if !paired[i] && !paired[j] {
            paired[i] = true;
            paired[j] = true;
            parent[j] = i;
        }
    }
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut group_of = vec![usize::MAX; n];
    for i in 0..n {
        let r = find(&mut parent, i);
        if group_of[r] == usize::MAX {
            group_of[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[group_of[r]].push(i);
    }
    groups
        .iter()
        .map(|g| {
            if g.len() == 1 {
                return pieces[g[0]].clone();
            }
            let members: Vec<&ListBox> = g.iter().map(|&i| &pieces[i]).collect();
            let joined = joined_box(&members);
            let lines: Vec<String> = members.iter().map(|b| b.line.to_string()).collect();
            warnings.push(
                joined.line,
                format!(
                    "door frame in {} pieces (lines {}) joined into one frame {:.2} m wide",
                    members.len(),
                    lines.join(", "),
                    joined.size[0]
                ),
            );
            joined
        })
        .collect()
}

/// One box around pieces of a frame, aligned with the frame's axis.
fn joined_box(members: &[&ListBox]) -> ListBox {
    let longest = members
        .iter()
        .max_by(|a, b| a.long_axis().1.total_cmp(&b.long_axis().1))
        .copied()
        .unwrap_or(members[0]);
    let axis = if members.iter().all(|b| is_post(b)) && members.len() >= 2 {
        (members[1].xy() - members[0].xy()).angle()
    } else {
        longest.long_axis().0
    };
    let u = Vec2::new(axis.cos(), axis.sin());
    let v = u.perp();
    let (mut a0, mut a1, mut c0, mut c1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    let (mut z0, mut z1) = (f64::INFINITY, f64::NEG_INFINITY);
    for b in members {
        for p in b.corners() {
            a0 = a0.min(p.dot(u));
            a1 = a1.max(p.dot(u));
            c0 = c0.min(p.dot(v));
            c1 = c1.max(p.dot(v));
        }
        z0 = z0.min(b.z_min());
        z1 = z1.max(b.z_max());
    }
    let centre = u * ((a0 + a1) / 2.0) + v * ((c0 + c1) / 2.0);
    let first = members
        .iter()
        .min_by_key(|b| b.line)
        .copied()
        .unwrap_or(members[0]);
    ListBox {
        line: first.line,
        id: first.id,
        label: first.label.clone(),
        centre: [centre.x, centre.y, (z0 + z1) / 2.0],
        size: [a1 - a0, c1 - c0, z1 - z0],
        heading_rad: axis,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn lb(line: usize, c: [f64; 3], s: [f64; 3], h: f64) -> ListBox {
        ListBox {
            line,
            id: line as u32,
            label: "door frame".into(),
            centre: c,
            size: s,
            heading_rad: h,
        }
    }

    #[test]
    fn three_pieces_become_one_frame_along_the_header() {
        // Jambs at y = -0.45 and 0.45 (x = 2), header across their tops, the wall along y.
        let pieces = [
            lb(1, [2.0, -0.45, 1.0], [0.15, 0.05, 2.0], 0.0),
            lb(
                2,
                [2.0, 0.0, 2.02],
                [0.9, 0.15, 0.04],
                std::f64::consts::FRAC_PI_2,
            ),
            lb(3, [2.0, 0.45, 1.0], [0.15, 0.05, 2.0], 0.1),
            // A frame elsewhere, in one piece.
            lb(4, [9.0, 0.0, 1.05], [1.0, 0.14, 2.1], 0.0),
        ];
        let mut w = Warnings::default();
        let f = join_frame_pieces(&pieces, &mut w);
        assert_eq!(f.len(), 2);
        let (axis, len, depth) = f[0].long_axis();
        assert!(super::super::list::axis_diff_rad(axis, std::f64::consts::FRAC_PI_2) < 1e-6);
        assert!((len - 0.95).abs() < 0.03, "{len}");
        assert!(depth < 0.2, "{depth}");
        assert!((f[0].z_max() - 2.04).abs() < 1e-9);
        assert_eq!(w.0.len(), 1);
        assert!(w.0[0].message.contains("lines 1, 2, 3"), "{}", w.0[0]);
        assert_eq!(f[1].centre, [9.0, 0.0, 1.05]);
    }

    #[test]
    fn two_lone_posts_a_door_apart_pair_up() {
        let pieces = [
            lb(1, [0.0, 0.0, 1.0], [0.13, 0.04, 2.05], 0.3),
            lb(2, [0.0, 0.9, 1.0], [0.13, 0.04, 2.05], -0.1),
            lb(3, [5.0, 0.0, 1.0], [0.13, 0.04, 2.05], 0.0),
        ];
        let mut w = Warnings::default();
        let f = join_frame_pieces(&pieces, &mut w);
        assert_eq!(f.len(), 2);
        assert!((f[0].long_axis().1 - 1.0).abs() < 0.1, "{:?}", f[0]);
        assert_eq!(f[1].line, 3);
    }
}
