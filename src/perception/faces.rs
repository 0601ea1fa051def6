//! Panorama faces: the current 360 panorama unwrapped into a ring of overlapping gnomonic
//! (pinhole) faces, the views a VLM grounds phrases on, and their encodings for the wire.
//!
//! The paper's `ground` "unwraps the onboard panorama into a few overlapping gnomonic faces, which
//! keeps resolution on small distant objects" (Methodology, Perception). [`faces`] cuts
//! [`FaceParams::count`] faces at equal azimuth spacing starting forward, each
//! [`FaceParams::fov_rad`] wide, from a panorama in the challenge's equirectangular projection
//! ([`Equirect`]); each [`Face`] keeps its [`Gnomonic`] model so a box on it becomes a bearing
//! (`perception::lift`). [`encode_png`] / [`encode_jpeg`] make the bytes a VLM receives
//! ([`Face::encode`] wraps them in an [`EncodedFace`]); [`thumbnail_jpeg`] makes the small copy
//! attached to MCP results as image content.
//!
//! ```no_run
//! use embodied_nav_mcp::perception::faces::{FaceFormat, FaceParams, faces};
//! # fn f(pano: &embodied_nav_mcp::contract::Image) -> Result<(), Box<dyn std::error::Error>> {
//! for face in faces(pano, &FaceParams::default())? {
//!     let png = face.encode(FaceFormat::Png)?;
//!     assert_eq!((png.width(), png.media_type()), (640, "image/png"));
//! }
//! # Ok(()) }
//! ```
//!
//! **Vertical limit.** The challenge panorama spans +-60 degrees of elevation (1920x640 at W/(2 pi)
//! pixels per radian). A level face's highest sample is at its top-centre pixel, at about
//! `fov/2` elevation, so faces up to 120 degrees wide stay inside; the default 110 degrees reaches
//! 55 degrees. A wider face would sample above or below the panorama, and there
//! `geometry::camera::resample_face` clamps to the panorama's edge row: those face rows repeat the
//! top (or bottom) panorama row, a smear with no information. [`FaceParams::within`] tells whether
//! a parameter set stays inside a panorama; [`faces`] does not refuse such a set (the smear is
//! harmless to a VLM) but logs a warning.

use std::fmt;

use image::codecs::jpeg::JpegEncoder;
use image::codecs::png::{CompressionType, FilterType as PngFilter, PngEncoder};
use image::imageops::FilterType;
use image::{ExtendedColorType, ImageEncoder, RgbImage};
use rayon::prelude::*;

use crate::contract::Image;
use std::sync::{Arc, Mutex};

use crate::geometry::camera::{Equirect, Gnomonic, ResampleMap};

/// How the panorama is cut; the configuration's `[faces]` section (`fov_deg` in the file).
#[derive(
    Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, schemars::JsonSchema,
)]
#[serde(default, deny_unknown_fields)]
pub struct FaceParams {
    /// Number of faces, at `360 / count` degree spacing starting forward (azimuth 0, then left).
    /// 4: the paper's four-face gnomonic projection (Experiments, detector setup).
    pub count: u32,
    /// Horizontal (= vertical) field of view of a face (rad; degrees in the file, `fov_deg`). 110
    /// degrees: with 4 faces, 20 degrees of overlap, so an object up to 20 degrees wide that
    /// straddles a seam is whole in one face.
    #[serde(rename = "fov_deg", with = "crate::perception::degrees")]
    #[schemars(with = "f64")]
    pub fov_rad: f64,
    /// Side of a square face (px). 640: the panorama's height, so a face keeps roughly the
    /// panorama's resolution at its centre (224 px/rad vs. the panorama's 306 px/rad).
    pub size_px: u32,
}

impl Default for FaceParams {
    fn default() -> Self {
        Self {
            count: 4,
            fov_rad: 110f64.to_radians(),
            size_px: 640,
        }
    }
}

impl FaceParams {
    /// The ring of face models these parameters cut.
    pub fn models(&self) -> Vec<Gnomonic> {
        Gnomonic::ring(self.count, self.fov_rad, self.size_px)
    }

    /// Highest elevation (rad) any face pixel centre samples: the top-centre pixel of a level face.
    pub fn max_elevation_rad(&self) -> f64 {
        let face = Gnomonic {
            yaw_rad: 0.0,
            fov_rad: self.fov_rad,
            size: self.size_px,
        };
        let d = face.direction_of(self.size_px as f64 / 2.0, 0.5);
        d.z.atan2(d.x.hypot(d.y))
    }

    /// Elevation (rad) up to which the faces' union covers every azimuth. A level face's vertical
    /// reach shrinks away from its axis (`tan(el) = tan(fov/2) cos(offset)`), and is least at the
    /// seams, `pi / count` from the nearest axis: 45.3 degrees for 4 faces of 110 degrees. Objects
    /// higher or lower than this near a seam are cut; the scanner sees from -15 degrees up, and the
    /// challenge's objects sit well inside.
    pub fn covered_elevation_rad(&self) -> f64 {
        let seam_offset_rad = std::f64::consts::PI / self.count.max(1) as f64;
        if seam_offset_rad >= self.fov_rad / 2.0 {
            return 0.0; // the faces leave gaps at the horizon
        }
        ((self.fov_rad / 2.0).tan() * seam_offset_rad.cos()).atan()
    }

    /// Whether every face pixel samples inside the panorama's vertical field of view (no clamped
    /// edge rows). The panorama's outermost pixel centres lie half a pixel inside its +-limit.
    pub fn within(&self, pano: &Equirect) -> bool {
        let half_span_rad = (pano.height as f64 / 2.0 - 0.5) / pano.pixels_per_rad();
        self.max_elevation_rad() <= half_span_rad
    }

    fn check(&self) -> Result<(), FaceError> {
        let fov_ok = self.fov_rad.is_finite() && self.fov_rad > 0.0 && self.fov_rad < 3.1;
        if self.count == 0 || self.size_px == 0 || self.size_px > MAX_FACE_SIDE_PX || !fov_ok {
            return Err(FaceError::BadParams(*self));
        }
        Ok(())
    }
}

/// Largest face side accepted (px): a guard against a configuration typo allocating gigabytes.
pub const MAX_FACE_SIDE_PX: u32 = 4096;

/// One gnomonic face: its camera model and its RGB8 pixels (row-major, `size * size * 3` bytes).
#[derive(Clone, PartialEq)]
pub struct Face {
    /// Position in the ring (0 = forward).
    pub index: u32,
    pub model: Gnomonic,
    pub rgb: Vec<u8>,
}

impl fmt::Debug for Face {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Face")
            .field("index", &self.index)
            .field("model", &self.model)
            .field("rgb_bytes", &self.rgb.len())
            .finish()
    }
}

impl Face {
    pub fn width(&self) -> u32 {
        self.model.size
    }
    pub fn height(&self) -> u32 {
        self.model.size
    }
    /// The face's pixels as an image buffer.
    fn buffer(&self) -> Result<RgbImage, FaceError> {
        RgbImage::from_raw(self.width(), self.height(), self.rgb.clone()).ok_or(
            FaceError::BadFace {
                expected_bytes: self.width() as usize * self.height() as usize * 3,
                actual_bytes: self.rgb.len(),
            },
        )
    }
    /// Encode for a VLM.
    pub fn encode(&self, format: FaceFormat) -> Result<EncodedFace, FaceError> {
        let bytes = match format {
            FaceFormat::Png => encode_png(self)?,
            FaceFormat::Jpeg { quality } => encode_jpeg(self, quality)?,
        };
        Ok(EncodedFace {
            index: self.index,
            model: self.model,
            format,
            bytes,
        })
    }
}

/// The image format a face is sent in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum FaceFormat {
    /// Lossless; the default, and the only format the simulator's VLM accepts (it reads the
    /// palette colours back exactly).
    #[default]
    Png,
    /// Smaller uploads to a remote VLM; `quality` 1..=100 (clamped).
    Jpeg { quality: u8 },
}

impl FaceFormat {
    /// The MIME type of the encoding, as data URLs and the Anthropic `media_type` name it.
    pub fn media_type(&self) -> &'static str {
        match self {
            FaceFormat::Png => "image/png",
            FaceFormat::Jpeg { .. } => "image/jpeg",
        }
    }
}

/// A face ready for a VLM: its model (to turn boxes into bearings) and its encoded bytes.
#[derive(Clone, PartialEq)]
pub struct EncodedFace {
    pub index: u32,
    pub model: Gnomonic,
    pub format: FaceFormat,
    pub bytes: Vec<u8>,
}

impl fmt::Debug for EncodedFace {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("EncodedFace")
            .field("index", &self.index)
            .field("model", &self.model)
            .field("format", &self.format)
            .field("bytes", &self.bytes.len())
            .finish()
    }
}

impl EncodedFace {
    /// Width of the encoded image (px): boxes are in these pixels.
    pub fn width(&self) -> u32 {
        self.model.size
    }
    /// Height of the encoded image (px).
    pub fn height(&self) -> u32 {
        self.model.size
    }
    /// MIME type of the bytes.
    pub fn media_type(&self) -> &'static str {
        self.format.media_type()
    }
}

/// Why faces could not be cut or encoded.
#[derive(Debug, thiserror::Error)]
pub enum FaceError {
    #[error(
        "the panorama is not RGB8 of its stated size: {width}x{height} needs {expected_bytes} bytes, got {actual_bytes}"
    )]
    BadPanorama {
        width: u32,
        height: u32,
        expected_bytes: usize,
        actual_bytes: usize,
    },
    #[error(
        "face parameters out of range (count >= 1, 0 < fov < 3.1 rad, 1 <= size <= {MAX_FACE_SIDE_PX}): {0:?}"
    )]
    BadParams(FaceParams),
    #[error("a face's pixel buffer has {actual_bytes} bytes, expected {expected_bytes}")]
    BadFace {
        expected_bytes: usize,
        actual_bytes: usize,
    },
    #[error("image encoding failed: {0}")]
    Encode(#[from] image::ImageError),
}

/// Cut the panorama into `params.count` gnomonic faces (bilinear, wrapping in azimuth; rows
/// beyond the panorama's vertical field of view repeat its edge rows, see the module doc).
/// The projection is the challenge's equirectangular model at the image's own size.
pub fn faces(pano: &Image, params: &FaceParams) -> Result<Vec<Face>, FaceError> {
    params.check()?;
    let expected_bytes = pano.width as usize * pano.height as usize * 3;
    if pano.width == 0 || pano.height == 0 || pano.rgb.len() != expected_bytes {
        return Err(FaceError::BadPanorama {
            width: pano.width,
            height: pano.height,
            expected_bytes,
            actual_bytes: pano.rgb.len(),
        });
    }
    let camera = Equirect {
        width: pano.width,
        height: pano.height,
    };
    if !params.within(&camera) {
        tracing::warn!(
            max_elevation_deg = params.max_elevation_rad().to_degrees(),
            "faces sample beyond the panorama's vertical field of view; edge rows are clamped"
        );
    }
    let maps = sampling_maps(&camera, params);
    let faces = maps
        .par_iter()
        .enumerate()
        .map(|(index, (model, map))| Face {
            index: index as u32,
            model: *model,
            rgb: map.apply(&pano.rgb),
        })
        .collect();
    Ok(faces)
}

type Maps = Arc<Vec<(Gnomonic, ResampleMap)>>;
/// Panorama width and height, face count, field of view bits, face size.
type MapKey = (u32, u32, u32, u64, u32);

/// The faces' sampling maps for this panorama size and these parameters, built once and kept: the
/// server cuts the same faces from every frame, and building a map is the trigonometric part.
fn sampling_maps(camera: &Equirect, params: &FaceParams) -> Maps {
    static CACHE: Mutex<Option<(MapKey, Maps)>> = Mutex::new(None);
    let key = (
        camera.width,
        camera.height,
        params.count,
        params.fov_rad.to_bits(),
        params.size_px,
    );
    let mut cache = CACHE
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    if let Some((k, maps)) = cache.as_ref()
        && *k == key
    {
        return maps.clone();
    }
    let maps: Maps = Arc::new(
        params
            .models()
            .into_par_iter()
            .map(|m| (m, ResampleMap::new(camera, &m)))
            .collect(),
    );
    *cache = Some((key, maps.clone()));
    maps
}

/// Lossless PNG of a face.
pub fn encode_png(face: &Face) -> Result<Vec<u8>, FaceError> {
    // The encoder panics on a buffer of the wrong length: check first.
    check_len(face)?;
    let mut out = Vec::new();
    // Fast compression: the face crosses loopback or a LAN once, and the default level costs tens
    // of milliseconds a face (ground's budget is 25 ms for all four); lossless either way.
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, PngFilter::Sub).write_image(
        &face.rgb,
        face.width(),
        face.height(),
        ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

/// JPEG of a face at `quality` (1..=100, clamped by the encoder).
pub fn encode_jpeg(face: &Face, quality: u8) -> Result<Vec<u8>, FaceError> {
    check_len(face)?;
    let mut out = Vec::new();
    JpegEncoder::new_with_quality(&mut out, quality).write_image(
        &face.rgb,
        face.width(),
        face.height(),
        ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

/// A downscaled JPEG whose longer side is at most `max_side_px` (never upscaled), for attaching
/// to MCP results as image content. A triangle filter averages the source pixels each thumbnail
/// pixel covers, so thin edges fade rather than alias.
pub fn thumbnail_jpeg(face: &Face, max_side_px: u32, quality: u8) -> Result<Vec<u8>, FaceError> {
    let buffer = face.buffer()?;
    let (w, h) = (face.width(), face.height());
    let longer = w.max(h);
    let side = max_side_px.max(1);
    let small = if longer > side {
        let scale = side as f64 / longer as f64;
        let nw = ((w as f64 * scale).round() as u32).clamp(1, side);
        let nh = ((h as f64 * scale).round() as u32).clamp(1, side);
        image::imageops::resize(&buffer, nw, nh, FilterType::Triangle)
    } else {
        buffer
    };
    let mut out = Vec::new();
    JpegEncoder::new_with_quality(&mut out, quality).write_image(
        small.as_raw(),
        small.width(),
        small.height(),
        ExtendedColorType::Rgb8,
    )?;
    Ok(out)
}

fn check_len(face: &Face) -> Result<(), FaceError> {
    let expected_bytes = face.width() as usize * face.height() as usize * 3;
    if face.rgb.len() != expected_bytes {
        return Err(FaceError::BadFace {
            expected_bytes,
            actual_bytes: face.rgb.len(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::direction;
    use crate::geometry::wrap_angle;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const BLOCK_PX: u32 = 16;

    /// A challenge-sized panorama of uniform 16x16 blocks, each a random colour.
    fn block_panorama(seed: u64) -> (Image, Vec<[u8; 3]>) {
        let cam = Equirect::CHALLENGE;
        let (bw, bh) = (cam.width / BLOCK_PX, cam.height / BLOCK_PX);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let colours: Vec<[u8; 3]> = (0..bw * bh).map(|_| rng.random()).collect();
        let mut rgb = Vec::with_capacity((cam.width * cam.height * 3) as usize);
        for row in 0..cam.height {
            for col in 0..cam.width {
                rgb.extend_from_slice(&colours[((row / BLOCK_PX) * bw + col / BLOCK_PX) as usize]);
            }
        }
        let image = Image {
            width: cam.width,
            height: cam.height,
            rgb,
        };
        (image, colours)
    }

    fn face_pixel(face: &Face, x: u32, y: u32) -> [u8; 3] {
        let i = ((y * face.width() + x) * 3) as usize;
        [face.rgb[i], face.rgb[i + 1], face.rgb[i + 2]]
    }

    fn inside(face: &Gnomonic, az: f64, el: f64, margin_px: f64) -> bool {
        let n = face.size as f64;
        face.project(direction(az, el)).is_some_and(|(x, y)| {
            x >= margin_px && x < n - margin_px && y >= margin_px && y < n - margin_px
        })
    }

    #[test]
    fn default_faces_cover_every_azimuth_with_a_seam_margin() {
        let params = FaceParams::default();
        let models = params.models();
        assert_eq!(models.len(), 4);
        assert!((models[1].yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        let covered = params.covered_elevation_rad();
        assert!(
            (covered.to_degrees() - 45.3).abs() < 0.1,
            "{}",
            covered.to_degrees()
        );
        for step in 0..1440 {
            let az = wrap_angle((step as f64 * 0.25).to_radians());
            for el in [-covered + 1e-6, -0.4, 0.0, 0.4, covered - 1e-6] {
                assert!(
                    models.iter().any(|m| inside(m, az, el, 0.0)),
                    "azimuth {az} elevation {el} is in no face"
                );
            }
            // An object just under 20 degrees wide centred here lies whole in one face (at a
            // seam, exactly 20 degrees touches both faces' edges).
            let half = 9.95f64.to_radians();
            assert!(
                models
                    .iter()
                    .any(|m| inside(m, az - half, 0.0, 0.0) && inside(m, az + half, 0.0, 0.0)),
                "a 20 degree object at azimuth {az} is cut by every face"
            );
        }
        // The bound is tight: just above it at a seam, no face sees.
        let seam = std::f64::consts::FRAC_PI_4;
        assert!(!models.iter().any(|m| inside(m, seam, covered + 0.01, 0.0)));
        // Far from a seam a face reaches higher.
        assert!(inside(&models[0], 0.0, 50f64.to_radians(), 0.0));
    }

    #[test]
    fn a_panorama_pixel_appears_where_the_face_projects_its_direction() {
        let (pano, colours) = block_panorama(7);
        let cam = Equirect::CHALLENGE;
        let cut = faces(&pano, &FaceParams::default()).unwrap_or_default();
        assert_eq!(cut.len(), 4);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut checked = [0usize; 4];
        for _ in 0..4000 {
            // A pixel at least 3 px inside its block: bilinear sampling within half a face pixel
            // (a face pixel spans at most 1.4 panorama px, at the face's centre) still reads
            // the block's colour.
            let col = rng.random_range(0..cam.width);
            let row = rng.random_range(0..cam.height);
            let (bc, br) = (col % BLOCK_PX, row % BLOCK_PX);
            if !(3..BLOCK_PX - 3).contains(&bc) || !(3..BLOCK_PX - 3).contains(&br) {
                continue;
            }
            let want =
                colours[((row / BLOCK_PX) * (cam.width / BLOCK_PX) + col / BLOCK_PX) as usize];
            let (az, el) = cam.pixel_bearing(col, row);
            for face in &cut {
                let n = face.width() as f64;
                let Some((x, y)) = face.model.project(direction(az, el)) else {
                    continue;
                };
                if !(0.0..n).contains(&x) || !(0.0..n).contains(&y) {
                    continue;
                }
                assert_eq!(
                    face_pixel(face, x as u32, y as u32),
                    want,
                    "pano ({col},{row}) -> face {} ({x:.1},{y:.1})",
                    face.index
                );
                checked[face.index as usize] += 1;
            }
        }
        assert!(
            checked.iter().all(|&c| c > 100),
            "checked per face: {checked:?}"
        );
    }

    #[test]
    fn png_round_trip_is_exact() {
        let (pano, _) = block_panorama(3);
        let params = FaceParams {
            size_px: 96,
            ..FaceParams::default()
        };
        let cut = faces(&pano, &params).unwrap_or_default();
        assert_eq!(cut.len(), 4);
        for face in &cut {
            let png = encode_png(face).unwrap_or_default();
            let back = image::load_from_memory_with_format(&png, image::ImageFormat::Png)
                .map(|i| i.to_rgb8());
            let back = back.unwrap_or_default();
            assert_eq!((back.width(), back.height()), (96, 96));
            assert_eq!(back.as_raw(), &face.rgb);
        }
    }

    #[test]
    fn jpeg_decodes_close_to_the_face() {
        let (pano, _) = block_panorama(5);
        let params = FaceParams {
            size_px: 128,
            ..FaceParams::default()
        };
        let face = &faces(&pano, &params).unwrap_or_default()[0];
        let encoded = face.encode(FaceFormat::Jpeg { quality: 90 });
        let encoded = encoded.map(|e| e.bytes).unwrap_or_default();
        let back = image::load_from_memory_with_format(&encoded, image::ImageFormat::Jpeg)
            .map(|i| i.to_rgb8())
            .unwrap_or_default();
        assert_eq!((back.width(), back.height()), (128, 128));
        let mean_err = back
            .as_raw()
            .iter()
            .zip(&face.rgb)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .sum::<f64>()
            / face.rgb.len() as f64;
        assert!(mean_err < 12.0, "mean abs error {mean_err}");
    }

    #[test]
    fn thumbnails_are_at_most_max_side_and_never_upscaled() {
        let (pano, _) = block_panorama(9);
        let face = &faces(&pano, &FaceParams::default()).unwrap_or_default()[0];
        for (max_side, want) in [(256, 256), (100, 100), (1, 1), (0, 1), (2000, 640)] {
            let jpeg = thumbnail_jpeg(face, max_side, 80).unwrap_or_default();
            let back = image::load_from_memory_with_format(&jpeg, image::ImageFormat::Jpeg)
                .map(|i| i.to_rgb8())
                .unwrap_or_default();
            assert_eq!(
                (back.width(), back.height()),
                (want, want),
                "max {max_side}"
            );
        }
    }

    #[test]
    fn default_fov_stays_inside_the_panorama_and_wider_faces_clamp_edge_rows() {
        let cam = Equirect::CHALLENGE;
        let default = FaceParams::default();
        assert!(default.within(&cam));
        assert!((default.max_elevation_rad().to_degrees() - 55.0).abs() < 0.2);
        let wide = FaceParams {
            fov_rad: 140f64.to_radians(),
            size_px: 64,
            count: 1,
        };
        assert!(!wide.within(&cam));
        // Top row red, bottom row green, the rest grey: a wide face's top and bottom centre pixels
        // lie beyond +-60 degrees and repeat the edge rows.
        let mut rgb = vec![128u8; (cam.width * cam.height * 3) as usize];
        let row_bytes = (cam.width * 3) as usize;
        for px in rgb[..row_bytes].chunks_mut(3) {
            px.copy_from_slice(&[255, 0, 0]);
        }
        let last = rgb.len() - row_bytes;
        for px in rgb[last..].chunks_mut(3) {
            px.copy_from_slice(&[0, 255, 0]);
        }
        let pano = Image {
            width: cam.width,
            height: cam.height,
            rgb,
        };
        let face = &faces(&pano, &wide).unwrap_or_default()[0];
        assert_eq!(face_pixel(face, 32, 0), [255, 0, 0]);
        assert_eq!(face_pixel(face, 32, 63), [0, 255, 0]);
        assert_eq!(face_pixel(face, 32, 32), [128, 128, 128]);
    }

    #[test]
    fn inconsistent_inputs_are_errors_not_panics() {
        let short = Image {
            width: 1920,
            height: 640,
            rgb: vec![0; 10],
        };
        assert!(matches!(
            faces(&short, &FaceParams::default()),
            Err(FaceError::BadPanorama { .. })
        ));
        let (pano, _) = block_panorama(1);
        for bad in [
            FaceParams {
                count: 0,
                ..FaceParams::default()
            },
            FaceParams {
                fov_rad: f64::NAN,
                ..FaceParams::default()
            },
            FaceParams {
                size_px: 0,
                ..FaceParams::default()
            },
        ] {
            assert!(matches!(faces(&pano, &bad), Err(FaceError::BadParams(_))));
        }
        let broken = Face {
            index: 0,
            model: FaceParams::default().models()[0],
            rgb: vec![1, 2, 3],
        };
        assert!(matches!(
            encode_png(&broken),
            Err(FaceError::BadFace { .. })
        ));
        assert!(matches!(
            thumbnail_jpeg(&broken, 64, 80),
            Err(FaceError::BadFace { .. })
        ));
    }
}
