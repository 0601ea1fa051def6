//! Colour words and their reference colours: the vocabulary a question uses ("the blue chair") and
//! the sim VLM resolves against the scene's colours. Per-class default colours for imported lists
//! without an attribute file live with the importer.

use super::scene::Rgb;

/// Colour words with a reference sRGB value, in the order they are tried.
pub const COLOUR_WORDS: &[(&str, Rgb)] = &[
    ("black", Rgb(25, 25, 25)),
    ("white", Rgb(240, 240, 240)),
    ("grey", Rgb(128, 128, 128)),
    ("red", Rgb(200, 30, 30)),
    ("orange", Rgb(240, 140, 30)),
    ("yellow", Rgb(235, 215, 40)),
    ("green", Rgb(40, 150, 60)),
    ("blue", Rgb(40, 80, 200)),
    ("purple", Rgb(120, 50, 160)),
    ("pink", Rgb(240, 150, 180)),
    ("brown", Rgb(120, 75, 40)),
    ("beige", Rgb(220, 200, 160)),
];

/// Spelling variants that name the same colour.
const ALIASES: &[(&str, &str)] = &[
    ("gray", "grey"),
    ("silver", "grey"),
    ("tan", "beige"),
    ("cream", "beige"),
    ("navy", "blue"),
    ("violet", "purple"),
];

/// The canonical colour word for `word`, if it is one ("Gray" -> "grey").
pub fn canonical_colour_word(word: &str) -> Option<&'static str> {
    let w = word.to_ascii_lowercase();
    COLOUR_WORDS
        .iter()
        .map(|(n, _)| *n)
        .find(|n| *n == w)
        .or_else(|| ALIASES.iter().find(|(a, _)| *a == w).map(|(_, n)| *n))
}

/// Reference colour of a colour word.
pub fn colour_of_word(word: &str) -> Option<Rgb> {
    let w = canonical_colour_word(word)?;
    COLOUR_WORDS.iter().find(|(n, _)| *n == w).map(|(_, c)| *c)
}

/// The colour word nearest an sRGB value (greys judged by saturation first, so a dark blue is not
/// called black).
pub fn nearest_colour_word(c: Rgb) -> &'static str {
    let (r, g, b) = (c.0 as f64, c.1 as f64, c.2 as f64);
    let max = r.max(g).max(b);
    let min = r.min(g).min(b);
    if max - min < 28.0 {
        return if max < 70.0 {
            "black"
        } else if min > 200.0 {
            "white"
        } else {
            "grey"
        };
    }
    COLOUR_WORDS
        .iter()
        .filter(|(n, _)| !matches!(*n, "black" | "white" | "grey"))
        .min_by(|a, b| dist2(c, a.1).total_cmp(&dist2(c, b.1)))
        .map(|(n, _)| *n)
        .unwrap_or("grey")
}

/// Distance that weighs hue over lightness: both colours scaled to full brightness, plus a smaller
/// term for the brightness difference (so dark blue stays blue, and brown differs from orange).
fn dist2(a: Rgb, b: Rgb) -> f64 {
    let scaled = |c: Rgb| {
        let m = (c.0.max(c.1).max(c.2) as f64).max(1.0);
        (
            [
                c.0 as f64 * 255.0 / m,
                c.1 as f64 * 255.0 / m,
                c.2 as f64 * 255.0 / m,
            ],
            m,
        )
    };
    let ((sa, ma), (sb, mb)) = (scaled(a), scaled(b));
    let hue: f64 = (0..3).map(|k| (sa[k] - sb[k]).powi(2)).sum();
    hue + 0.5 * (ma - mb).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn words_round_trip_and_aliases() {
        for (w, c) in COLOUR_WORDS {
            assert_eq!(nearest_colour_word(*c), *w);
        }
        assert_eq!(canonical_colour_word("Gray"), Some("grey"));
        assert_eq!(nearest_colour_word(Rgb(20, 30, 90)), "blue");
        assert_eq!(colour_of_word("magenta"), None);
    }
}
