//! `summary.png`: the mean score per arm per question kind, as grouped bars, drawn with the crate's
//! `image` drawing and a 3x5 pixel font of its own.
//!
//! Not plotters: without a font feature its text drawing panics ("The font implementation is
//! unable to draw text"); `ttf` loads system fonts through font-kit and fontconfig, and
//! `ab_glyph` needs a font file we would have to ship. A bar chart with labels needs neither.

use image::{Rgb, RgbImage};

/// What the plot shows: `values[kind][arm]`, fractions 0..1 (`None`: the arm has no episode of
/// that kind).
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryData {
    pub kinds: Vec<String>,
    pub arms: Vec<String>,
    pub values: Vec<Vec<Option<f64>>>,
}

/// Font pixels per glyph pixel.
const SCALE: i64 = 2;
/// Horizontal advance of one character (3 columns and a gap).
const ADVANCE: i64 = 4 * SCALE;
/// Plot area height (px): 100% is this tall.
pub const PLOT_H: i64 = 300;
pub const TOP: i64 = 70;
pub const LEFT: i64 = 60;
const RIGHT: i64 = 30;
const BOTTOM: i64 = 50;
pub const BAR_W: i64 = 36;
const BAR_GAP: i64 = 2;
const GROUP_GAP: i64 = 40;

const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
const INK: Rgb<u8> = Rgb([30, 30, 30]);
const GRID: Rgb<u8> = Rgb([225, 225, 225]);
/// Arm colours, in arm order (repeating past eight).
pub const PALETTE: [[u8; 3]; 8] = [
    [31, 119, 180],
    [255, 127, 14],
    [44, 160, 44],
    [214, 39, 40],
    [148, 103, 189],
    [140, 86, 75],
    [227, 119, 194],
    [127, 127, 127],
];

/// 3x5 glyphs, one row per entry, bit 2 = left column.
fn glyph(c: char) -> [u8; 5] {
    match c.to_ascii_uppercase() {
        'A' => [2, 5, 7, 5, 5],
        'B' => [6, 5, 6, 5, 6],
        'C' => [3, 4, 4, 4, 3],
        'D' => [6, 5, 5, 5, 6],
        'E' => [7, 4, 6, 4, 7],
        'F' => [7, 4, 6, 4, 4],
        'G' => [3, 4, 5, 5, 3],
        'H' => [5, 5, 7, 5, 5],
        'I' => [7, 2, 2, 2, 7],
        'J' => [1, 1, 1, 5, 2],
        'K' => [5, 5, 6, 5, 5],
        'L' => [4, 4, 4, 4, 7],
        'M' => [5, 7, 7, 5, 5],
        'N' => [6, 5, 5, 5, 5],
        'O' => [2, 5, 5, 5, 2],
        'P' => [6, 5, 6, 4, 4],
        'Q' => [2, 5, 5, 6, 3],
        'R' => [6, 5, 6, 5, 5],
        'S' => [3, 4, 2, 1, 6],
        'T' => [7, 2, 2, 2, 2],
        'U' => [5, 5, 5, 5, 7],
        'V' => [5, 5, 5, 5, 2],
        'W' => [5, 5, 7, 7, 5],
        'X' => [5, 5, 2, 5, 5],
        'Y' => [5, 5, 2, 2, 2],
        'Z' => [7, 1, 2, 4, 7],
        '0' => [7, 5, 5, 5, 7],
        '1' => [2, 6, 2, 2, 7],
        '2' => [7, 1, 7, 4, 7],
        '3' => [7, 1, 7, 1, 7],
        '4' => [5, 5, 7, 1, 1],
        '5' => [7, 4, 7, 1, 7],
        '6' => [7, 4, 7, 5, 7],
        '7' => [7, 1, 1, 1, 1],
        '8' => [7, 5, 7, 5, 7],
        '9' => [7, 5, 7, 1, 7],
        ' ' => [0, 0, 0, 0, 0],
        '_' => [0, 0, 0, 0, 7],
        '.' => [0, 0, 0, 0, 2],
        ',' => [0, 0, 0, 2, 4],
        '-' => [0, 0, 7, 0, 0],
        '+' => [0, 2, 7, 2, 0],
        '=' => [0, 7, 0, 7, 0],
        ':' => [0, 2, 0, 2, 0],
        '%' => [5, 1, 2, 4, 5],
        '/' => [1, 1, 2, 4, 4],
        '(' => [1, 2, 2, 2, 1],
        ')' => [4, 2, 2, 2, 4],
        _ => [7, 5, 5, 5, 7],
    }
}

/// Width of `text` in pixels.
pub fn text_width(text: &str) -> i64 {
    let n = text.chars().count() as i64;
    if n == 0 { 0 } else { n * ADVANCE - SCALE }
}

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, c);
    }
}

fn rect(img: &mut RgbImage, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb<u8>) {
    for y in y0.min(y1)..y0.max(y1) {
        for x in x0.min(x1)..x0.max(x1) {
            put(img, x, y, c);
        }
    }
}

/// Draw `text` with its top-left corner at `(x, y)`.
pub fn draw_text(img: &mut RgbImage, x: i64, y: i64, text: &str, c: Rgb<u8>) {
    for (i, ch) in text.chars().enumerate() {
        let g = glyph(ch);
        for (row, bits) in g.iter().enumerate() {
            for col in 0..3 {
                if bits & (4 >> col) != 0 {
                    let (px, py) = (x + i as i64 * ADVANCE + col * SCALE, y + row as i64 * SCALE);
                    rect(img, px, py, px + SCALE, py + SCALE, c);
                }
            }
        }
    }
}

/// A kind's label under its group.
fn kind_label(kind: &str) -> String {
    kind.replace('_', " ")
}

fn group_width(data: &SummaryData) -> i64 {
    let bars = data.arms.len() as i64 * (BAR_W + BAR_GAP) - BAR_GAP;
    let label = data
        .kinds
        .iter()
        .map(|k| text_width(&kind_label(k)))
        .max()
        .unwrap_or(0);
    bars.max(label) + GROUP_GAP
}

/// The pixel rectangle `(x0, x1, y_top, y_bottom)` of one bar (`value` 0..1).
pub fn bar_rect(data: &SummaryData, kind: usize, arm: usize, value: f64) -> (i64, i64, i64, i64) {
    let gw = group_width(data);
    let bars = data.arms.len() as i64 * (BAR_W + BAR_GAP) - BAR_GAP;
    let x0 = LEFT
        + GROUP_GAP / 2
        + kind as i64 * gw
        + (gw - GROUP_GAP - bars) / 2
        + arm as i64 * (BAR_W + BAR_GAP);
    let bottom = TOP + PLOT_H;
    let top = bottom - (value.clamp(0.0, 1.0) * PLOT_H as f64).round() as i64;
    (x0, x0 + BAR_W, top, bottom)
}

/// The summary plot.
pub fn draw_summary(data: &SummaryData) -> RgbImage {
    let gw = group_width(data);
    let legend_w: i64 = data.arms.iter().map(|a| 14 + 6 + text_width(a) + 18).sum();
    let title = "MEAN SCORE PER ARM AND KIND (% OF POINTS / HITS / EXACT)";
    let plot_w = (data.kinds.len() as i64 * gw).max(1);
    let w = (LEFT + plot_w + RIGHT)
        .max(LEFT + legend_w + RIGHT)
        .max(LEFT + text_width(title) + RIGHT);
    let h = TOP + PLOT_H + BOTTOM;
    let mut img = RgbImage::from_pixel(w as u32, h as u32, WHITE);
    draw_text(&mut img, LEFT, 12, title, INK);
    // Legend.
    let mut x = LEFT;
    for (i, a) in data.arms.iter().enumerate() {
        let c = Rgb(PALETTE[i % PALETTE.len()]);
        rect(&mut img, x, 36, x + 14, 50, c);
        draw_text(&mut img, x + 20, 38, a, INK);
        x += 14 + 6 + text_width(a) + 18;
    }
    // Grid and its labels every 25%.
    let bottom = TOP + PLOT_H;
    for k in 0..=4 {
        let y = bottom - k * PLOT_H / 4;
        rect(&mut img, LEFT, y, LEFT + plot_w, y + 1, GRID);
        let label = format!("{}%", k * 25);
        draw_text(&mut img, LEFT - 8 - text_width(&label), y - 5, &label, INK);
    }
    rect(&mut img, LEFT, TOP, LEFT + 1, bottom + 1, INK);
    rect(&mut img, LEFT, bottom, LEFT + plot_w, bottom + 1, INK);
    for (ki, kind) in data.kinds.iter().enumerate() {
        for ai in 0..data.arms.len() {
            let v = data
                .values
                .get(ki)
                .and_then(|r| r.get(ai))
                .copied()
                .flatten();
            let (x0, x1, top, _) = bar_rect(data, ki, ai, v.unwrap_or(0.0));
            let label = match v {
                Some(v) => {
                    rect(
                        &mut img,
                        x0,
                        top,
                        x1,
                        bottom,
                        Rgb(PALETTE[ai % PALETTE.len()]),
                    );
                    format!("{}", (v * 100.0).round() as i64)
                }
                None => "NA".to_string(),
            };
            let lx = x0 + (BAR_W - text_width(&label)) / 2;
            draw_text(&mut img, lx, top - 14, &label, INK);
        }
        let label = kind_label(kind);
        let centre = LEFT + ki as i64 * gw + gw / 2;
        draw_text(
            &mut img,
            centre - text_width(&label) / 2,
            bottom + 12,
            &label,
            INK,
        );
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    fn data() -> SummaryData {
        SummaryData {
            kinds: vec!["numerical".into()],
            arms: vec!["full".into(), "naive".into()],
            values: vec![vec![Some(0.5), Some(1.0)]],
        }
    }

    #[test]
    fn bars_are_as_tall_as_their_scores() {
        let d = data();
        let img = draw_summary(&d);
        // The plot's bottom is at TOP + PLOT_H = 370; a 50% bar is 150 px tall, 100% is 300.
        assert_eq!(bar_rect(&d, 0, 0, 0.5).2, 220);
        assert_eq!(bar_rect(&d, 0, 1, 1.0).2, 70);
        let (x0, x1, _, _) = bar_rect(&d, 0, 0, 0.5);
        let mid = ((x0 + x1) / 2) as u32;
        assert_eq!(*img.get_pixel(mid, 221), Rgb(PALETTE[0]));
        assert_eq!(*img.get_pixel(mid, 369), Rgb(PALETTE[0]));
        assert_ne!(
            *img.get_pixel(mid, 200),
            Rgb(PALETTE[0]),
            "above the 50% bar"
        );
        let (x0, x1, _, _) = bar_rect(&d, 0, 1, 1.0);
        assert_eq!(*img.get_pixel(((x0 + x1) / 2) as u32, 80), Rgb(PALETTE[1]));
        // Bars of one group sit side by side, BAR_W wide with a 2 px gap.
        assert_eq!(
            bar_rect(&d, 0, 1, 0.0).0 - bar_rect(&d, 0, 0, 0.0).0,
            BAR_W + 2
        );
    }

    #[test]
    fn the_font_draws_its_glyphs() {
        let mut img = RgbImage::from_pixel(20, 12, WHITE);
        draw_text(&mut img, 0, 0, "T1", INK);
        // T: the top row is full, then the middle column.
        for x in 0..6 {
            assert_eq!(*img.get_pixel(x, 0), INK, "T's bar at {x}");
        }
        assert_eq!(*img.get_pixel(0, 4), WHITE);
        assert_eq!(*img.get_pixel(2, 4), INK);
        // 1 starts 8 px on: its top row is the middle column only.
        assert_eq!(*img.get_pixel(8, 0), WHITE);
        assert_eq!(*img.get_pixel(10, 0), INK);
        assert_eq!(text_width("T1"), 14);
        assert_eq!(text_width(""), 0);
    }
}
