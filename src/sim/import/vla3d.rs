//! VLA-3D's `<scene>_object_result.csv` (the challenge's attribute files have the same columns): as a
//! source of colours for an `object_list.txt` ([`parse_attributes`]), or as the object list itself
//! ([`parse_objects`]: centre `object_bbox_cx/cy/cz`, size `object_bbox_xlength/ylength/zlength`,
//! yaw `object_bbox_heading`, label `raw_label`, else `nyu40_label`, else `nyu_label`).
//!
//! Columns are found by name in any order, other columns are ignored, `_` or an empty cell means no
//! value. Missing columns are tolerated where a default makes sense (no heading: 0 with a warning;
//! no `object_id`: the row number); the box columns are required. Numbers are strict: a cell that is
//! not a finite number is an error naming the line and the column.

use std::collections::HashMap;

use super::list::{ImportError, ListBox, Warnings, fix_sizes};
use crate::sim::colours::canonical_colour_word;
use crate::sim::scene::Rgb;

/// Colour facts of one object from the attribute file.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ColourAttr {
    pub rgb: Option<Rgb>,
    pub word: Option<String>,
}

/// Whether a text is a VLA-3D object CSV: its first non-blank line is a comma-separated header
/// naming `object_id` and the box centre.
pub fn looks_like_vla3d(text: &str) -> bool {
    text.lines()
        .map(|l| l.trim_start_matches('\u{feff}').trim())
        .find(|l| !l.is_empty())
        .is_some_and(|h| {
            let cols: Vec<String> = csv_fields(h).iter().map(|c| c.to_lowercase()).collect();
            cols.len() > 1 && cols.iter().any(|c| c == "object_bbox_cx")
        })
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

/// The header and the records of a CSV text, with 1-based line numbers, blank lines skipped.
struct Table<'a> {
    header_line: usize,
    columns: Vec<String>,
    records: Vec<(usize, &'a str)>,
}

impl<'a> Table<'a> {
    fn parse(text: &'a str, empty: impl Fn(String) -> ImportError) -> Result<Self, ImportError> {
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(i, l)| (i + 1, l.trim_start_matches('\u{feff}')))
            .filter(|(_, l)| !l.trim().is_empty());
        let (header_line, header) = lines
            .next()
            .ok_or_else(|| empty("empty file (expected a header with `object_id`)".into()))?;
        let columns = csv_fields(header)
            .into_iter()
            .map(|c| c.to_lowercase())
            .collect();
        Ok(Self {
            header_line,
            columns,
            records: lines.collect(),
        })
    }
    fn find(&self, name: &str) -> Option<usize> {
        self.columns.iter().position(|c| c == name)
    }
}

/// A cell's value: `None` for a missing column, an empty cell or `_`.
fn cell(fields: &[String], col: Option<usize>) -> Option<&str> {
    col.and_then(|c| fields.get(c))
        .map(String::as_str)
        .filter(|v| !v.is_empty() && *v != "_")
}

/// An id cell: an integer, or a float with no fraction ("12.0", as some exports write them).
fn parse_id(text: &str) -> Option<u32> {
    text.parse::<u32>().ok().or_else(|| {
        text.parse::<f64>()
            .ok()
            .filter(|x| x.fract() == 0.0 && *x >= 0.0 && *x <= u32::MAX as f64)
            .map(|x| x as u32)
    })
}

/// Parse a VLA-3D `<scene>_object_result.csv` for its colours, keyed by object id.
pub fn parse_attributes(text: &str) -> Result<HashMap<u32, ColourAttr>, ImportError> {
    let table = Table::parse(text, |message| ImportError::Attributes { line: 1, message })?;
    let id_col = table
        .find("object_id")
        .ok_or_else(|| ImportError::Attributes {
            line: table.header_line,
            message: format!(
                "no `object_id` column in header ({})",
                table.columns.join(", ")
            ),
        })?;
    let cols = ColourColumns::find(&table);
    if cols.rgb.iter().all(Option::is_none) && cols.word.is_none() {
        return Err(ImportError::Attributes {
            line: table.header_line,
            message: "no colour columns (object_color_r1/g1/b1, object_color_scheme1)".into(),
        });
    }
    let mut out = HashMap::new();
    for &(line, record) in &table.records {
        let fields = csv_fields(record);
        let err = |message: String| ImportError::Attributes { line, message };
        let id_text = cell(&fields, Some(id_col)).ok_or_else(|| err("missing object_id".into()))?;
        let id = parse_id(id_text).ok_or_else(|| {
            err(format!(
                "object_id `{id_text}` is not a non-negative integer"
            ))
        })?;
        out.insert(id, cols.read(&fields).map_err(err)?);
    }
    Ok(out)
}

const RGB_NAMES: [&str; 3] = ["object_color_r1", "object_color_g1", "object_color_b1"];

/// Where the dominant colour's columns are.
struct ColourColumns {
    rgb: [Option<usize>; 3],
    word: Option<usize>,
}

impl ColourColumns {
    fn find(table: &Table) -> Self {
        Self {
            rgb: RGB_NAMES.map(|n| table.find(n)),
            word: table.find("object_color_scheme1"),
        }
    }
    /// The colour of one record; `Err` is the message for a bad cell.
    fn read(&self, fields: &[String]) -> Result<ColourAttr, String> {
        let mut channels = [None; 3];
        for (k, col) in self.rgb.iter().enumerate() {
            if let Some(t) = cell(fields, *col) {
                let x: f64 = t
                    .parse()
                    .map_err(|_| format!("{} `{t}` is not a number", RGB_NAMES[k]))?;
                if !(0.0..=255.0).contains(&x) {
                    return Err(format!("{} {x} is outside 0..255", RGB_NAMES[k]));
                }
                channels[k] = Some(x.round() as u8);
            }
        }
        let rgb = match channels {
            [Some(r), Some(g), Some(b)] => Some(Rgb(r, g, b)),
            [None, None, None] => None,
            _ => return Err("colour has some of r1/g1/b1 but not all three".into()),
        };
        let word = cell(fields, self.word).map(|w| {
            canonical_colour_word(w)
                .map(str::to_string)
                .unwrap_or_else(|| w.to_lowercase())
        });
        Ok(ColourAttr { rgb, word })
    }
}

/// The box columns, in [`ListBox`] order: centre x, y, z, then size, then heading.
const BOX_COLUMNS: [&str; 6] = [
    "object_bbox_cx",
    "object_bbox_cy",
    "object_bbox_cz",
    "object_bbox_xlength",
    "object_bbox_ylength",
    "object_bbox_zlength",
];
const HEADING_COLUMN: &str = "object_bbox_heading";
/// Label columns, first with a value wins.
const LABEL_COLUMNS: [&str; 3] = ["raw_label", "nyu40_label", "nyu_label"];
/// The label of a row with none of [`LABEL_COLUMNS`].
pub const NO_LABEL: &str = "object";

/// A VLA-3D object CSV read as the object list: the boxes and, by id, their colours.
#[derive(Debug)]
pub struct Vla3dObjects {
    pub boxes: Vec<ListBox>,
    pub colours: HashMap<u32, ColourAttr>,
}

/// Parse a VLA-3D object CSV as the object list. Errors are [`ImportError::List`] with the CSV line.
pub fn parse_objects(text: &str, warnings: &mut Warnings) -> Result<Vla3dObjects, ImportError> {
    let table = Table::parse(text, |message| ImportError::List { line: 1, message })?;
    let header_err = |message: String| ImportError::List {
        line: table.header_line,
        message,
    };
    let mut box_cols = [0usize; 6];
    for (k, name) in BOX_COLUMNS.iter().enumerate() {
        box_cols[k] = table
            .find(name)
            .ok_or_else(|| header_err(format!("no `{name}` column in the header")))?;
    }
    let id_col = table.find("object_id");
    if id_col.is_none() {
        warnings.push(
            table.header_line,
            "no `object_id` column: ids are the row numbers from 0".into(),
        );
    }
    let heading_col = table.find(HEADING_COLUMN);
    if heading_col.is_none() {
        warnings.push(
            table.header_line,
            format!("no `{HEADING_COLUMN}` column: every box is axis-aligned (heading 0)"),
        );
    }
    let label_cols = LABEL_COLUMNS.map(|n| table.find(n));
    if label_cols.iter().all(Option::is_none) {
        warnings.push(
            table.header_line,
            format!(
                "no label column (raw_label, nyu40_label, nyu_label): every box is `{NO_LABEL}`"
            ),
        );
    }
    let colour_cols = ColourColumns::find(&table);
    let mut out = Vla3dObjects {
        boxes: Vec::with_capacity(table.records.len()),
        colours: HashMap::new(),
    };
    for (row, &(line, record)) in table.records.iter().enumerate() {
        let fields = csv_fields(record);
        let err = |message: String| ImportError::List { line, message };
        let number = |col: usize, name: &str| -> Result<f64, ImportError> {
            let t =
                cell(&fields, Some(col)).ok_or_else(|| err(format!("no value for `{name}`")))?;
            match t.parse::<f64>() {
                Ok(x) if x.is_finite() => Ok(x),
                Ok(_) => Err(err(format!("{name} `{t}` is not finite"))),
                Err(_) => Err(err(format!("{name} `{t}` is not a number"))),
            }
        };
        let id = match id_col {
            Some(c) => {
                let t =
                    cell(&fields, Some(c)).ok_or_else(|| err("no value for `object_id`".into()))?;
                parse_id(t)
                    .ok_or_else(|| err(format!("object_id `{t}` is not a non-negative integer")))?
            }
            None => u32::try_from(row).map_err(|_| err("too many rows".into()))?,
        };
        let mut v = [0.0; 6];
        for k in 0..6 {
            v[k] = number(box_cols[k], BOX_COLUMNS[k])?;
        }
        let heading_rad = match heading_col {
            Some(c) if cell(&fields, Some(c)).is_some() => number(c, HEADING_COLUMN)?,
            Some(_) => {
                warnings.push(line, format!("no `{HEADING_COLUMN}`: heading 0"));
                0.0
            }
            None => 0.0,
        };
        let label = label_cols
            .iter()
            .find_map(|c| cell(&fields, *c))
            .map(str::to_string);
        let label = match label {
            Some(l) => l,
            None => {
                warnings.push(line, format!("no label: imported as `{NO_LABEL}`"));
                NO_LABEL.to_string()
            }
        };
        let mut size = [v[3], v[4], v[5]];
        fix_sizes(line, &label, &[v[0], v[1], v[2]], &mut size, warnings)?;
        let colour = colour_cols.read(&fields).map_err(err)?;
        if colour != ColourAttr::default() {
            out.colours.insert(id, colour);
        }
        out.boxes.push(ListBox {
            line,
            id,
            label,
            centre: [v[0], v[1], v[2]],
            size,
            heading_rad,
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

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

    const HEADER: &str = "object_id,raw_label,nyu40_label,object_bbox_cx,object_bbox_cy,object_bbox_cz,object_bbox_xlength,object_bbox_ylength,object_bbox_zlength,object_bbox_heading,object_color_r1,object_color_g1,object_color_b1,object_color_scheme1";

    #[test]
    fn objects_csv_reads_boxes_labels_and_colours() {
        let text = format!(
            "{HEADER}\n3,Office Chair,chair,1,2,0.45,0.5,0.6,0.9,0.3,10,20,30,black\n4,_,table,0,0,0.4,1,1,0.8,0,_,_,_,_\n"
        );
        assert!(looks_like_vla3d(&text));
        assert!(!looks_like_vla3d("0 1 0 0.45 0.5 0.5 0.9 0 \"chair\"\n"));
        let mut w = Warnings::default();
        let o = parse_objects(&text, &mut w).unwrap();
        assert!(w.0.is_empty(), "{:?}", w.0);
        assert_eq!(o.boxes.len(), 2);
        assert_eq!(o.boxes[0].label, "Office Chair");
        assert_eq!(o.boxes[0].line, 2);
        assert_eq!(o.boxes[0].centre, [1.0, 2.0, 0.45]);
        assert_eq!(o.boxes[0].size, [0.5, 0.6, 0.9]);
        assert_eq!(o.boxes[0].heading_rad, 0.3);
        assert_eq!(o.boxes[1].label, "table", "raw `_` falls back to nyu40");
        assert_eq!(o.colours[&3].rgb, Some(Rgb(10, 20, 30)));
        assert!(!o.colours.contains_key(&4));
    }

    #[test]
    fn objects_csv_missing_columns_and_bad_numbers() {
        let mut w = Warnings::default();
        let text = "raw_label,object_bbox_cx,object_bbox_cy,object_bbox_cz,object_bbox_xlength,object_bbox_ylength,object_bbox_zlength\nlamp,0,0,1,0.3,0.3,0.5\n";
        let o = parse_objects(text, &mut w).unwrap();
        assert_eq!(o.boxes[0].id, 0);
        assert_eq!(w.0.len(), 2, "{:?}", w.0);
        let bad = format!("{HEADER}\n3,chair,chair,1,two,0.45,0.5,0.6,0.9,0.3,_,_,_,_\n");
        let e = parse_objects(&bad, &mut w).unwrap_err().to_string();
        assert_eq!(e, "line 2: object_bbox_cy `two` is not a number");
        let e = parse_objects("object_id,raw_label\n1,chair\n", &mut w)
            .unwrap_err()
            .to_string();
        assert_eq!(e, "line 1: no `object_bbox_cx` column in the header");
    }
}
