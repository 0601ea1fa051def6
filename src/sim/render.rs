//! The 360 camera: 1920x640 equirectangular RGB images in exactly the challenge's projection
//! ([`Equirect`], `semanticScanGeneration.cpp`), rendered on demand (ARCHITECTURE invariant 8).
//!
//! The camera sits [`CAMERA_OFFSET_Z_M`] (0.235 m, `cameraOffsetZ`) above the sensor pose, axes
//! aligned with the sensor (x forward, y left, z up). Pixel (col, row) shows what the ray through its
//! centre ([`Equirect::pixel_bearing`]) meets first, so a map point projected with
//! [`Equirect::pixel`] lands on the pixel that shows it. Colours are flat palette entries
//! ([`Palette`]): no shading, no anti-aliasing, so a pixel decodes to an object id exactly, and a
//! person still recognises the room because objects keep (nearly) their real colours while
//! structure is grey.
//!
//! ```no_run
//! # use embodied_nav_mcp::sim::{palette::Palette, render::render_panorama, scene::Scene};
//! # use embodied_nav_mcp::geometry::Pose;
//! # fn f(scene: &Scene) {
//! let palette = Palette::new(scene);
//! let image = render_panorama(scene, &palette, &Pose::new(0.0, 0.0, 0.75, 0.0));
//! assert_eq!((image.width, image.height), (1920, 640));
//! # }
//! ```

use std::path::PathBuf;
use std::sync::OnceLock;

use anyhow::Context;

use crate::contract::Image;
use crate::geometry::Pose;
use crate::geometry::camera::{CAMERA_OFFSET_Z_M, Equirect};

use super::lidar::SENSOR_HEIGHT_M;
use super::palette::Palette;
use super::raycast::{AngularRaster, RasterError, RayHit, RayOrigin, Surface, cast, cast_map};
use super::scene::Scene;

/// The ray raster of an equirectangular camera: one ray through each pixel centre.
pub fn camera_raster(camera: &Equirect) -> Result<AngularRaster, RasterError> {
    let step = -1.0 / camera.pixels_per_rad();
    let (az0, _) = camera.pixel_bearing(0, 0);
    let elevations = (0..camera.height)
        .map(|row| camera.pixel_bearing(0, row).1)
        .collect();
    AngularRaster::new(az0, step, camera.width as usize, elevations)
}

/// The challenge camera's raster, built once.
fn challenge_raster() -> &'static AngularRaster {
    static RASTER: OnceLock<AngularRaster> = OnceLock::new();
    RASTER.get_or_init(|| {
        // 1920 columns of 2 pi / 1920 and rows within +-60 degrees always form a valid raster.
        camera_raster(&Equirect::CHALLENGE)
            .unwrap_or_else(|e| unreachable!("challenge raster: {e}"))
    })
}

/// Where the camera's rays start for sensor pose `pose`.
pub fn camera_origin(pose: &Pose) -> RayOrigin {
    RayOrigin {
        position: pose.position() + crate::geometry::Vec3::new(0.0, 0.0, CAMERA_OFFSET_Z_M),
        yaw_rad: pose.yaw_rad,
    }
}

/// Render the camera image seen from sensor pose `pose` (the camera sits 0.235 m above it).
pub fn render_panorama(scene: &Scene, palette: &Palette, pose: &Pose) -> Image {
    render_with(
        scene,
        palette,
        pose,
        &Equirect::CHALLENGE,
        challenge_raster(),
    )
}

/// Render through any equirectangular camera; `raster` must be `camera_raster(camera)`.
pub fn render_with(
    scene: &Scene,
    palette: &Palette,
    pose: &Pose,
    camera: &Equirect,
    raster: &AngularRaster,
) -> Image {
    let rgb = |c: super::scene::Rgb| [c.0, c.1, c.2];
    let objects: Vec<[u8; 3]> = (0..scene.objects.len())
        .map(|i| rgb(palette.colour_of_surface(scene, Surface::Object(i as u32))))
        .collect();
    let structures: Vec<[u8; 3]> = (0..scene.structures.len())
        .map(|i| rgb(palette.colour_of_surface(scene, Surface::Structure(i as u32))))
        .collect();
    let sky = rgb(palette.colour_of_surface(scene, Surface::Nothing));
    let floor = rgb(palette.colour_of_surface(scene, Surface::Floor));
    let pixels = cast_map(scene, raster, &camera_origin(pose), |h: &RayHit| {
        match h.surface {
            Surface::Nothing => sky,
            Surface::Floor => floor,
            Surface::Object(i) => objects[i as usize],
            Surface::Structure(i) => structures[i as usize],
        }
    });
    Image {
        width: camera.width,
        height: camera.height,
        rgb: pixels.into_flattened(),
    }
}

/// What each pixel of the challenge camera shows and how far away it is (row-major): the depth
/// and semantic images the Unity simulator also publishes.
pub fn render_hits(scene: &Scene, pose: &Pose) -> Vec<RayHit> {
    cast(scene, challenge_raster(), &camera_origin(pose))
}

/// Arguments of `sim render`.
#[derive(clap::Args, Debug)]
pub struct RenderArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: PathBuf,
    /// Sensor pose on the floor plan, `x,y,yaw` (metres, metres, radians); z is the platform's
    /// 0.75 m sensor height.
    #[arg(long, allow_hyphen_values = true, default_value = "0,0,0")]
    pub pose: String,
    /// Output PNG.
    #[arg(long)]
    pub out: PathBuf,
}

/// Parse `x,y,yaw` into a sensor pose at the platform's sensor height.
pub fn parse_pose(text: &str) -> anyhow::Result<Pose> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, yaw] = parts.as_slice() else {
        anyhow::bail!("pose {text:?}: expected x,y,yaw");
    };
    let num = |s: &str, what: &str| -> anyhow::Result<f64> {
        let v: f64 = s
            .parse()
            .with_context(|| format!("pose {text:?}: {what} {s:?} is not a number"))?;
        anyhow::ensure!(v.is_finite(), "pose {text:?}: {what} is not finite");
        Ok(v)
    };
    Ok(Pose::new(
        num(x, "x")?,
        num(y, "y")?,
        SENSOR_HEIGHT_M,
        num(yaw, "yaw")?,
    ))
}

/// Save an image as PNG.
pub fn save_png(image: &Image, path: &std::path::Path) -> anyhow::Result<()> {
    let buffer = image::RgbImage::from_raw(image.width, image.height, image.rgb.clone())
        .context("image buffer does not match its size")?;
    buffer
        .save_with_format(path, image::ImageFormat::Png)
        .with_context(|| format!("writing {}", path.display()))
}

pub fn run(args: &RenderArgs) -> anyhow::Result<()> {
    let pose = parse_pose(&args.pose)?;
    let scene = super::scene_io::load_scene(&args.scene)?;
    let palette = Palette::new(&scene);
    let image = render_panorama(&scene, &palette, &pose);
    save_png(&image, &args.out)?;
    tracing::info!(
        scene = %scene.name,
        objects = scene.objects.len(),
        out = %args.out.display(),
        "rendered panorama"
    );
    Ok(())
}

/// Scenes built in code for the tests of the renderer, the lidar and the top-down maps.
#[cfg(test)]
pub(crate) mod demo {
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    use crate::sim::scene::{Rgb, Scene, SceneObject, Spawn, Structure, StructureKind};

    fn structure(kind: StructureKind, centre: [f64; 3], size: [f64; 3]) -> Structure {
        Structure {
            kind,
            centre,
            size,
            heading_rad: 0.0,
            synthesised: false,
        }
    }

    pub(crate) fn object(
        id: u32,
        label: &str,
        centre: [f64; 3],
        size: [f64; 3],
        heading_rad: f64,
        colour: Rgb,
    ) -> SceneObject {
        SceneObject {
            id,
            label: label.into(),
            centre,
            size,
            heading_rad,
            colour,
            colour_name: None,
            attributes: Default::default(),
        }
    }

    pub(crate) fn empty(name: &str) -> Scene {
        Scene {
            name: name.into(),
            description: None,
            spawn: Spawn::default(),
            objects: Vec::new(),
            structures: Vec::new(),
            traversable: None,
        }
    }

    /// Walls of a `length` x `width` room centred on the origin, 2.6 m high, with a door gap in the
    /// +x wall (jambs, lintel and an open door leaf), plus a floor and a ceiling box.
    pub(crate) fn room(length_m: f64, width_m: f64) -> Vec<Structure> {
        let (hl, hw, h, t) = (length_m / 2.0, width_m / 2.0, 2.6, 0.1);
        let door_w = 0.9;
        let side = (width_m - door_w) / 2.0;
        vec![
            structure(
                StructureKind::Floor,
                [0.0, 0.0, -0.05],
                [length_m, width_m, 0.1],
            ),
            structure(
                StructureKind::Ceiling,
                [0.0, 0.0, h + 0.05],
                [length_m, width_m, 0.1],
            ),
            structure(StructureKind::Wall, [-hl, 0.0, h / 2.0], [t, width_m, h]),
            structure(StructureKind::Wall, [0.0, hw, h / 2.0], [length_m, t, h]),
            structure(StructureKind::Wall, [0.0, -hw, h / 2.0], [length_m, t, h]),
            structure(
                StructureKind::Wall,
                [hl, hw - side / 2.0, h / 2.0],
                [t, side, h],
            ),
            structure(
                StructureKind::Wall,
                [hl, -hw + side / 2.0, h / 2.0],
                [t, side, h],
            ),
            structure(
                StructureKind::Jamb,
                [hl, door_w / 2.0 + 0.03, 1.05],
                [0.14, 0.06, 2.1],
            ),
            structure(
                StructureKind::Jamb,
                [hl, -door_w / 2.0 - 0.03, 1.05],
                [0.14, 0.06, 2.1],
            ),
            structure(
                StructureKind::Lintel,
                [hl, 0.0, 2.35],
                [t, door_w + 0.12, 0.5],
            ),
            Structure {
                kind: StructureKind::Door,
                centre: [hl - 0.45, door_w / 2.0 - 0.02, 1.05],
                size: [0.9, 0.04, 2.1],
                heading_rad: 0.0,
                synthesised: false,
            },
        ]
    }

    /// A furnished 20 x 16 m hall with `count` objects (at most about 200): tables with cups and
    /// books on them, chairs, sofas, cabinets, plants, rugs (floor items) and ceiling lamps
    /// (overhead), one per cell of a jittered 13 x 10 grid from `seed`, leaving the spawn free.
    pub(crate) fn furnished(count: u32, seed: u64) -> Scene {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut scene = empty("demo_furnished");
        scene.structures = room(20.0, 16.0);
        let kinds: &[(&str, [f64; 3], Rgb)] = &[
            ("table", [1.2, 0.7, 0.75], Rgb(120, 75, 40)),
            ("chair", [0.5, 0.5, 0.9], Rgb(40, 80, 200)),
            ("sofa", [2.0, 0.9, 0.85], Rgb(200, 30, 30)),
            ("cabinet", [0.8, 0.45, 1.1], Rgb(220, 200, 160)),
            ("potted plant", [0.4, 0.4, 1.0], Rgb(40, 150, 60)),
            ("rug", [1.6, 1.0, 0.02], Rgb(120, 50, 160)),
            ("ceiling lamp", [0.4, 0.4, 0.3], Rgb(235, 215, 40)),
            ("trash can", [0.35, 0.35, 0.5], Rgb(25, 25, 25)),
            ("bookshelf", [1.0, 0.35, 1.8], Rgb(240, 140, 30)),
            ("armchair", [0.8, 0.8, 0.9], Rgb(240, 150, 180)),
        ];
        let mut id = 1;
        let (cols, rows) = (13, 10);
        for cell in 0..cols * rows {
            if id > count {
                break;
            }
            let (cx, cy) = (cell % cols, cell / cols);
            let x = -9.0 + 18.0 * (cx as f64 + 0.5) / cols as f64 + rng.random_range(-0.15..0.15);
            let y = -7.0 + 14.0 * (cy as f64 + 0.5) / rows as f64 + rng.random_range(-0.15..0.15);
            if x.abs() < 1.2 && y.abs() < 1.2 {
                continue; // the spawn stays free
            }
            let (label, size, colour) = kinds[rng.random_range(0..kinds.len())];
            let heading = rng.random_range(-0.4..0.4);
            let z = match label {
                "ceiling lamp" => 2.6 - 0.15,
                _ => size[2] / 2.0,
            };
            scene
                .objects
                .push(object(id, label, [x, y, z], size, heading, colour));
            id += 1;
            if label == "table" && id <= count {
                let (label, size, colour) = if rng.random_bool(0.5) {
                    ("cup", [0.08, 0.08, 0.1], Rgb(240, 240, 240))
                } else {
                    ("book", [0.25, 0.18, 0.05], Rgb(200, 30, 30))
                };
                let z = 0.75 + size[2] / 2.0;
                scene.objects.push(object(
                    id,
                    label,
                    [x + rng.random_range(-0.3..0.3), y, z],
                    size,
                    heading,
                    colour,
                ));
                id += 1;
            }
        }
        scene
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashSet;

    use super::demo::{empty, furnished, object, room};
    use super::*;
    use crate::geometry::Vec3;
    use crate::sim::scene::{Rgb, Structure, StructureKind};

    fn pixel_rgb(image: &Image, col: u32, row: u32) -> Rgb {
        let i = ((row * image.width + col) * 3) as usize;
        Rgb(image.rgb[i], image.rgb[i + 1], image.rgb[i + 2])
    }

    /// The camera-frame direction of a map point seen from sensor pose `pose`.
    fn camera_direction(pose: &Pose, p: Vec3) -> Vec3 {
        pose.to_local(p) - Vec3::new(0.0, 0.0, CAMERA_OFFSET_Z_M)
    }

    #[test]
    fn a_projected_box_centre_shows_that_objects_colour() {
        let scene = furnished(120, 3);
        let palette = Palette::new(&scene);
        let pose = Pose::new(0.2, -0.3, SENSOR_HEIGHT_M, 0.7);
        let image = render_panorama(&scene, &palette, &pose);
        let hits = render_hits(&scene, &pose);
        let cam = Equirect::CHALLENGE;
        let mut checked = 0;
        for (i, o) in scene.objects.iter().enumerate() {
            let d = camera_direction(&pose, Vec3::new(o.centre[0], o.centre[1], o.centre[2]));
            let Some((col, row)) = cam.pixel(d) else {
                continue;
            };
            let hit = hits[(row * cam.width + col) as usize];
            // The pixel's own ray must meet this box (it passes within half a pixel of the
            // centre) and shows it unless something else is nearer along that ray.
            let (az, el) = cam.pixel_bearing(col, row);
            let ray = crate::geometry::camera::direction(az, el).rotated_z(pose.yaw_rad);
            let entry = o.bbox().ray_hit(camera_origin(&pose).position, ray);
            assert!(entry.is_some(), "object {}: pixel ray misses its box", o.id);
            if hit.range_m + 1e-9 < entry.unwrap_or(0.0) {
                continue;
            }
            assert_eq!(hit.surface, Surface::Object(i as u32), "object {}", o.id);
            assert_eq!(
                pixel_rgb(&image, col, row),
                palette.colour_of(o.id).unwrap_or(Rgb(1, 2, 3))
            );
            assert_eq!(palette.object_at(pixel_rgb(&image, col, row)), Some(o.id));
            checked += 1;
        }
        assert!(checked >= 10, "only {checked} object centres were in view");
    }

    #[test]
    fn pixel_bearing_round_trips_through_rendered_pixels() {
        // A single box straight ahead: every pixel showing it has a centre ray that enters it, and
        // the entry point projects back onto the same pixel.
        let mut scene = empty("one box");
        scene.objects.push(object(
            5,
            "box",
            [3.0, 0.5, 0.9],
            [0.6, 0.8, 0.7],
            0.4,
            Rgb(40, 150, 60),
        ));
        let palette = Palette::new(&scene);
        let pose = Pose::new(0.0, 0.0, SENSOR_HEIGHT_M, 0.1);
        let image = render_panorama(&scene, &palette, &pose);
        let hits = render_hits(&scene, &pose);
        let cam = Equirect::CHALLENGE;
        let colour = palette.colour_of(5).unwrap_or(Rgb(1, 2, 3));
        let mut count = 0;
        for row in 0..cam.height {
            for col in 0..cam.width {
                if pixel_rgb(&image, col, row) != colour {
                    continue;
                }
                count += 1;
                let (az, el) = cam.pixel_bearing(col, row);
                let d = crate::geometry::camera::direction(az, el);
                let range = hits[(row * cam.width + col) as usize].range_m;
                let p = pose.to_map(d * range + Vec3::new(0.0, 0.0, CAMERA_OFFSET_Z_M));
                assert!(
                    scene.objects[0].bbox().grown_xy(1e-9).contains(p) || {
                        let b = scene.objects[0].bbox();
                        (p.z - b.z_min()).abs() < 1e-9 || (p.z - b.z_max()).abs() < 1e-9
                    }
                );
                assert_eq!(cam.pixel(camera_direction(&pose, p)), Some((col, row)));
            }
        }
        assert!(count > 1000, "box covers {count} pixels");
    }

    #[test]
    fn an_object_behind_a_wall_is_absent() {
        let mut scene = empty("hidden");
        scene.structures.push(Structure {
            kind: StructureKind::Wall,
            centre: [2.0, 0.0, 1.5],
            size: [0.1, 6.0, 3.0],
            heading_rad: 0.0,
            synthesised: false,
        });
        scene.objects.push(object(
            1,
            "hidden chair",
            [3.0, 0.0, 0.45],
            [0.5, 0.5, 0.9],
            0.0,
            Rgb(200, 30, 30),
        ));
        scene.objects.push(object(
            2,
            "visible chair",
            [-2.0, 0.0, 0.45],
            [0.5, 0.5, 0.9],
            0.0,
            Rgb(40, 80, 200),
        ));
        let palette = Palette::new(&scene);
        let image = render_panorama(&scene, &palette, &Pose::new(0.0, 0.0, SENSOR_HEIGHT_M, 0.0));
        let colours: HashSet<Rgb> = image
            .rgb
            .chunks_exact(3)
            .map(|p| Rgb(p[0], p[1], p[2]))
            .collect();
        assert!(!colours.contains(&palette.colour_of(1).unwrap_or(Rgb(1, 2, 3))));
        assert!(colours.contains(&palette.colour_of(2).unwrap_or(Rgb(1, 2, 3))));
        assert!(colours.contains(&crate::sim::palette::WALL_GREY));
    }

    #[test]
    fn floor_appears_below_the_horizon_at_the_right_elevation() {
        let scene = empty("bare");
        let palette = Palette::new(&scene);
        let pose = Pose::new(0.0, 0.0, SENSOR_HEIGHT_M, 0.0);
        let image = render_panorama(&scene, &palette, &pose);
        let hits = render_hits(&scene, &pose);
        let cam = Equirect::CHALLENGE;
        let h = SENSOR_HEIGHT_M + CAMERA_OFFSET_Z_M;
        for row in 0..cam.height {
            let (_, el) = cam.pixel_bearing(0, row);
            let c = pixel_rgb(&image, 700, row);
            let hit = hits[(row * cam.width + 700) as usize];
            if el < 0.0 {
                assert_eq!(c, crate::sim::palette::FLOOR_GREY, "row {row}");
                assert!((hit.range_m - h / (-el).sin()).abs() < 1e-9);
            } else {
                assert_eq!(c, crate::sim::palette::SKY, "row {row}");
            }
        }
    }

    #[test]
    fn rendering_twice_gives_identical_bytes() {
        let scene = furnished(120, 11);
        let palette = Palette::new(&scene);
        let pose = Pose::new(-1.0, 1.5, SENSOR_HEIGHT_M, -2.0);
        let a = render_panorama(&scene, &palette, &pose);
        let b = render_panorama(&scene, &Palette::new(&scene), &pose);
        assert_eq!(a, b);
        assert_eq!(a.rgb.len(), 1920 * 640 * 3);
    }

    #[test]
    fn every_pixel_is_a_palette_entry_or_grey() {
        let mut scene = furnished(60, 5);
        scene.structures.extend(room(20.0, 20.0));
        let palette = Palette::new(&scene);
        let image = render_panorama(&scene, &palette, &Pose::new(0.5, 0.5, SENSOR_HEIGHT_M, 0.0));
        for p in image.rgb.chunks_exact(3) {
            let c = Rgb(p[0], p[1], p[2]);
            assert!(
                c.0 == c.1 && c.1 == c.2 || palette.object_at(c).is_some(),
                "{c:?}"
            );
        }
    }

    #[test]
    fn pose_text_parses_and_rejects_garbage() {
        let p = parse_pose("-1.5, 2,0.25").unwrap_or_default();
        assert_eq!(p, Pose::new(-1.5, 2.0, SENSOR_HEIGHT_M, 0.25));
        assert!(parse_pose("1,2").is_err());
        assert!(parse_pose("1,x,3").is_err());
        assert!(parse_pose("1,2,NaN").is_err());
    }

    /// Writes `target/render-demo/pano_*.png` for a person to look at:
    /// `cargo test --lib sim::render::tests::write_demo -- --ignored`.
    #[test]
    #[ignore]
    fn write_demo_panoramas() {
        let scene = furnished(120, 3);
        let palette = Palette::new(&scene);
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/render-demo");
        std::fs::create_dir_all(&dir).unwrap_or_default();
        for (name, pose) in [
            ("spawn", Pose::new(0.0, 0.0, SENSOR_HEIGHT_M, 0.0)),
            ("corner", Pose::new(-4.5, -3.5, SENSOR_HEIGHT_M, 0.6)),
        ] {
            let image = render_panorama(&scene, &palette, &pose);
            if let Err(e) = save_png(&image, &dir.join(format!("pano_{name}.png"))) {
                panic!("{e:#}");
            }
        }
    }
}
