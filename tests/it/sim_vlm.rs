//! The simulated VLM over real HTTP on loopback (issue #2, item 7): grounding in gnomonic faces
//! resampled from rendered panoramas, occlusion, colour and size words, the calibrated model
//! distance, and the protocol's refusals. The client is a std `TcpStream` speaking HTTP/1.1.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};

use embodied_nav_mcp::contract::vlm::{VlmAnswer, grounding_prompt, parse_answer};
use embodied_nav_mcp::geometry::camera::{CAMERA_OFFSET_Z_M, Equirect, Gnomonic, resample_face};
use embodied_nav_mcp::geometry::{OrientedBox, Pose, Vec2, Vec3};
use embodied_nav_mcp::sim::palette::Palette;
use embodied_nav_mcp::sim::render::render_panorama;
use embodied_nav_mcp::sim::scene::{Rgb, Scene, SceneObject, Structure, StructureKind};
use embodied_nav_mcp::sim::scene_io::load_scene;
use embodied_nav_mcp::sim::vlm::look::sightings;
use embodied_nav_mcp::sim::vlm::wire::png_data_url;
use embodied_nav_mcp::sim::vlm::{RgbImage, Sighting, SimVlm, VlmParams};
use rand::{Rng, SeedableRng};
use serde_json::{Value, json};

/// Faces as the server cuts them: 90 degrees, 640 px square.
const FACE_SIZE: u32 = 640;
const FACE_FOV_DEG: f64 = 90.0;
/// Sensor height above the floor (`vehicleHeight` 0.75 m).
const SENSOR_Z_M: f64 = 0.75;

// ---------------------------------------------------------------- HTTP client

fn http(addr: SocketAddr, method: &str, path: &str, body: &[u8]) -> (u16, String) {
    let mut s = TcpStream::connect(addr).expect("connect to the sim VLM");
    let head = format!(
        "{method} {path} HTTP/1.1\r\nHost: {addr}\r\nContent-Type: application/json\r\n\
         Content-Length: {}\r\nConnection: close\r\n\r\n",
        body.len()
    );
    s.write_all(head.as_bytes()).expect("write head");
    s.write_all(body).expect("write body");
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("read response");
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .expect("response head");
    let head = String::from_utf8_lossy(&raw[..split]).to_string();
    let status: u16 = head
        .split_whitespace()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("status code");
    let mut body = raw[split + 4..].to_vec();
    if head
        .to_ascii_lowercase()
        .contains("transfer-encoding: chunked")
    {
        body = dechunk(&body);
    }
    (status, String::from_utf8(body).expect("utf-8 body"))
}

fn dechunk(mut b: &[u8]) -> Vec<u8> {
    let mut out = Vec::new();
    loop {
        let eol = b.windows(2).position(|w| w == b"\r\n").expect("chunk size");
        let n = usize::from_str_radix(String::from_utf8_lossy(&b[..eol]).trim(), 16).expect("hex");
        if n == 0 {
            return out;
        }
        out.extend_from_slice(&b[eol + 2..eol + 2 + n]);
        b = &b[eol + 4 + n..];
    }
}

fn request_body(phrase: &str, image_url: &str, width: u32, height: u32) -> String {
    json!({
        "model": "sim-vlm",
        "temperature": 0,
        "messages": [{"role": "user", "content": [
            {"type": "text", "text": grounding_prompt(phrase, width, height)},
            {"type": "image_url", "image_url": {"url": image_url}}
        ]}]
    })
    .to_string()
}

/// Ask for `phrase` in `face`; the parsed answer (strictly, as the server's client parses it).
fn ground(vlm: &SimVlm, phrase: &str, face: &RgbImage) -> VlmAnswer {
    let url = png_data_url(face).expect("encode PNG");
    let body = request_body(phrase, &url, face.width, face.height);
    let (status, text) = http(vlm.addr(), "POST", "/v1/chat/completions", body.as_bytes());
    assert_eq!(status, 200, "{text}");
    let v: Value = serde_json::from_str(&text).expect("JSON completion");
    assert_eq!(v["object"], "chat.completion");
    let content = v["choices"][0]["message"]["content"]
        .as_str()
        .expect("message content");
    parse_answer(content, face.width, face.height).expect("box answer")
}

// ---------------------------------------------------------------- scenes and faces

fn face(scene: &Scene, palette: &Palette, pose: &Pose, yaw_rad: f64) -> RgbImage {
    let pano = render_panorama(scene, palette, pose);
    cut(&pano, yaw_rad)
}

/// The four faces at 0, 90, 180 and 270 degrees from one render.
fn four_faces(scene: &Scene, palette: &Palette, pose: &Pose) -> Vec<RgbImage> {
    let pano = render_panorama(scene, palette, pose);
    (0..4)
        .map(|k| cut(&pano, k as f64 * std::f64::consts::FRAC_PI_2))
        .collect()
}

fn cut(pano: &embodied_nav_mcp::contract::Image, yaw_rad: f64) -> RgbImage {
    let cam = Equirect {
        width: pano.width,
        height: pano.height,
    };
    let g = Gnomonic {
        yaw_rad,
        fov_rad: FACE_FOV_DEG.to_radians(),
        size: FACE_SIZE,
    };
    RgbImage {
        width: FACE_SIZE,
        height: FACE_SIZE,
        rgb: resample_face(&cam, &pano.rgb, &g),
    }
}

/// The objects really visible in a face: exact palette colours, components of 20 px or more.
fn truth(face: &RgbImage, palette: &Palette) -> Vec<Sighting> {
    sightings(face, palette, 20)
}

fn object(id: u32, label: &str, centre: [f64; 3], size: [f64; 3], colour: Rgb) -> SceneObject {
    SceneObject {
        id,
        label: label.into(),
        centre,
        size,
        heading_rad: 0.3,
        colour,
        colour_name: None,
        attributes: Default::default(),
    }
}

fn structure(kind: StructureKind, centre: [f64; 3], size: [f64; 3]) -> Structure {
    Structure {
        kind,
        centre,
        size,
        heading_rad: 0.0,
        synthesised: false,
    }
}

/// A room seen from the origin facing +x: a small blue chair and a big red chair in view, a coffee
/// table, and a green chair hidden behind a partition wall (with `wall`).
fn chair_room(wall: bool) -> Scene {
    let mut structures = vec![structure(
        StructureKind::Floor,
        [3.0, 0.0, -0.05],
        [14.0, 12.0, 0.1],
    )];
    if wall {
        structures.push(structure(
            StructureKind::Wall,
            [5.0, 1.5, 1.25],
            [0.2, 3.0, 2.5],
        ));
    }
    Scene {
        name: "chair_room".into(),
        description: None,
        spawn: Default::default(),
        objects: vec![
            object(
                1,
                "chair",
                [6.5, 1.5, 0.45],
                [0.5, 0.5, 0.9],
                Rgb(40, 150, 60),
            ),
            object(
                2,
                "chair",
                [3.0, -1.0, 0.45],
                [0.5, 0.5, 0.9],
                Rgb(40, 80, 200),
            ),
            object(
                3,
                "chair",
                [4.0, -2.2, 0.55],
                [0.8, 0.8, 1.1],
                Rgb(200, 30, 30),
            ),
            object(
                4,
                "coffee table",
                [2.5, 0.8, 0.225],
                [1.0, 0.6, 0.45],
                Rgb(120, 75, 40),
            ),
        ],
        structures,
        traversable: None,
    }
}

fn origin() -> Pose {
    Pose::new(0.0, 0.0, SENSOR_Z_M, 0.0)
}

fn iou(a: [f64; 4], b: [f64; 4]) -> f64 {
    let ix = (a[2].min(b[2]) - a[0].max(b[0])).max(0.0);
    let iy = (a[3].min(b[3]) - a[1].max(b[1])).max(0.0);
    let inter = ix * iy;
    let area = |r: [f64; 4]| (r[2] - r[0]) * (r[3] - r[1]);
    inter / (area(a) + area(b) - inter)
}

fn bbox_f64(s: &Sighting) -> [f64; 4] {
    s.bbox_px.map(f64::from)
}

/// The fixture scenes, every one of them.
fn fixture_scenes() -> Vec<Scene> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/scenes");
    let mut paths: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    paths.sort();
    assert!(!paths.is_empty(), "no fixture scenes in {}", dir.display());
    paths
        .iter()
        .map(|p| load_scene(p).unwrap_or_else(|e| panic!("{e}")))
        .collect()
}

/// Sensor poses in a scene: the spawn and up to `extra` seeded points at least 0.6 m clear of every
/// obstacle, inside the box spanned by the structure (or the objects when there is none).
fn poses(scene: &Scene, extra: usize, seed: u64) -> Vec<Pose> {
    let boxes: Vec<OrientedBox> = scene.obstacle_boxes();
    let extent: Vec<OrientedBox> = if scene
        .structures
        .iter()
        .any(|s| matches!(s.kind, StructureKind::Wall))
    {
        scene
            .structures
            .iter()
            .filter(|s| matches!(s.kind, StructureKind::Wall))
            .map(Structure::bbox)
            .collect()
    } else {
        scene.objects.iter().map(SceneObject::bbox).collect()
    };
    let (mut lo, mut hi) = (Vec2::new(f64::MAX, f64::MAX), Vec2::new(f64::MIN, f64::MIN));
    for b in &extent {
        for c in b.corners_xy() {
            lo = Vec2::new(lo.x.min(c.x), lo.y.min(c.y));
            hi = Vec2::new(hi.x.max(c.x), hi.y.max(c.y));
        }
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![Pose::new(
        scene.spawn.x,
        scene.spawn.y,
        SENSOR_Z_M,
        scene.spawn.yaw_rad,
    )];
    for _ in 0..2000 {
        if out.len() > extra {
            break;
        }
        let p = Vec2::new(rng.random_range(lo.x..hi.x), rng.random_range(lo.y..hi.y));
        if boxes.iter().all(|b| b.distance_xy(p) >= 0.6) {
            out.push(Pose::new(p.x, p.y, SENSOR_Z_M, rng.random_range(-3.1..3.1)));
        }
    }
    out
}

// ---------------------------------------------------------------- grounding

#[test]
fn one_box_per_visible_chair_and_none_behind_the_wall() {
    let scene = chair_room(true);
    let palette = Palette::new(&scene);
    let f = face(&scene, &palette, &origin(), 0.0);
    let seen = truth(&f, &palette);
    let visible: Vec<u32> = seen.iter().map(|s| s.object_id).collect();
    assert!(visible.contains(&2) && visible.contains(&3), "{visible:?}");
    assert!(
        !visible.contains(&1),
        "the green chair must be hidden by the wall"
    );

    let vlm = SimVlm::start(scene, VlmParams::exact()).expect("start");
    let a = ground(&vlm, "the chair", &f);
    let mut got: Vec<[f64; 4]> = a.boxes.iter().map(|b| b.bbox_2d).collect();
    let mut want: Vec<[f64; 4]> = seen
        .iter()
        .filter(|s| [2, 3].contains(&s.object_id))
        .map(bbox_f64)
        .collect();
    got.sort_by(|a, b| a[0].total_cmp(&b[0]));
    want.sort_by(|a, b| a[0].total_cmp(&b[0]));
    assert_eq!(got, want, "exact boxes are the palette-decoded ones");
    assert!(a.boxes.iter().all(|b| b.label == "chair"));
    vlm.shutdown();

    // Without the wall the same chair is seen: the wall, not the chair, made the difference.
    let open = chair_room(false);
    let palette = Palette::new(&open);
    let f = face(&open, &palette, &origin(), 0.0);
    assert!(truth(&f, &palette).iter().any(|s| s.object_id == 1));
    let vlm = SimVlm::start(open, VlmParams::exact()).expect("start");
    assert_eq!(ground(&vlm, "chairs", &f).boxes.len(), 3);
}

#[test]
fn colour_and_size_words_pick_the_named_chair() {
    let scene = chair_room(true);
    let palette = Palette::new(&scene);
    let f = face(&scene, &palette, &origin(), 0.0);
    let seen = truth(&f, &palette);
    let box_of = |id: u32| {
        seen.iter()
            .find(|s| s.object_id == id)
            .map(bbox_f64)
            .expect("visible")
    };
    let vlm = SimVlm::start(scene, VlmParams::exact()).expect("start");
    let only = |phrase: &str| {
        let a = ground(&vlm, phrase, &f);
        assert_eq!(a.boxes.len(), 1, "{phrase}: {a:?}");
        a.boxes[0].bbox_2d
    };
    assert_eq!(only("the blue chair near the window"), box_of(2));
    assert_eq!(only("the red chair"), box_of(3));
    assert_eq!(only("the big chair"), box_of(3));
    assert_eq!(only("the largest chair next to the table"), box_of(3));
    assert_eq!(only("the small chair"), box_of(2));
    assert_eq!(only("the table"), box_of(4));
    assert!(ground(&vlm, "the green chair", &f).boxes.is_empty());
    assert!(ground(&vlm, "the sofa", &f).boxes.is_empty());
}

/// With imperfections on, most visible objects are still found (IoU >= 0.5 with the truth).
#[test]
fn with_imperfections_most_objects_are_found() {
    let (mut asked, mut found) = (0usize, 0usize);
    for scene in fixture_scenes() {
        let palette = Palette::new(&scene);
        let vlm = SimVlm::start(scene.clone(), VlmParams::default()).expect("start");
        for pose in poses(&scene, 2, 7) {
            for f in four_faces(&scene, &palette, &pose) {
                let seen = truth(&f, &palette);
                let mut labels: Vec<&str> = seen
                    .iter()
                    .filter_map(|s| scene.object(s.object_id).map(|o| o.label.as_str()))
                    .collect();
                labels.sort();
                labels.dedup();
                for label in labels {
                    let a = ground(&vlm, &format!("the {label}"), &f);
                    for s in seen
                        .iter()
                        .filter(|s| scene.object(s.object_id).is_some_and(|o| o.label == label))
                    {
                        asked += 1;
                        if a.boxes.iter().any(|b| iou(b.bbox_2d, bbox_f64(s)) >= 0.5) {
                            found += 1;
                        }
                    }
                }
            }
        }
    }
    let rate = found as f64 / asked.max(1) as f64;
    eprintln!("imperfect sim VLM found {found} of {asked} visible objects ({rate:.3})");
    assert!(asked >= 50, "too few visible objects: {asked}");
    assert!((0.75..0.99).contains(&rate), "found rate {rate}");
}

/// The model's own `distance_m` over many objects: median absolute error 2.8 +- 0.3 m against the
/// true distance from the camera to the object's box centre (the paper measured 2.80 m).
#[test]
fn model_distance_median_absolute_error_is_near_2_8_m() {
    let mut errors = Vec::new();
    let mut longer = 0usize;
    for scene in fixture_scenes() {
        let palette = Palette::new(&scene);
        let vlm = SimVlm::start(scene.clone(), VlmParams::default()).expect("start");
        for pose in poses(&scene, 4, 11) {
            let camera = Vec3::new(pose.x, pose.y, pose.z + CAMERA_OFFSET_Z_M);
            for f in four_faces(&scene, &palette, &pose) {
                let seen = truth(&f, &palette);
                // One request per class in view, as the server's client asks.
                let mut labels: Vec<&str> = seen
                    .iter()
                    .filter_map(|s| scene.object(s.object_id).map(|o| o.label.as_str()))
                    .collect();
                labels.sort();
                labels.dedup();
                let answers: HashMap<&str, VlmAnswer> = labels
                    .iter()
                    .map(|l| (*l, ground(&vlm, &format!("the {l}"), &f)))
                    .collect();
                for s in &seen {
                    let Some(o) = scene.object(s.object_id) else {
                        continue;
                    };
                    let truth_box = bbox_f64(s);
                    let best = answers[o.label.as_str()]
                        .boxes
                        .iter()
                        .filter(|b| iou(b.bbox_2d, truth_box) >= 0.5)
                        .max_by(|x, y| {
                            iou(x.bbox_2d, truth_box).total_cmp(&iou(y.bbox_2d, truth_box))
                        });
                    let Some(d) = best.and_then(|b| b.distance_m) else {
                        continue;
                    };
                    let c = o.centre;
                    let truth_m = (Vec3::new(c[0], c[1], c[2]) - camera).norm();
                    errors.push((d - truth_m).abs());
                    if d > truth_m {
                        longer += 1;
                    }
                }
            }
        }
    }
    assert!(errors.len() >= 100, "too few objects: {}", errors.len());
    errors.sort_by(f64::total_cmp);
    let median = errors[errors.len() / 2];
    let long_share = longer as f64 / errors.len() as f64;
    eprintln!(
        "sim VLM distance_m: median absolute error {median:.3} m over {} objects, {:.0} % long",
        errors.len(),
        100.0 * long_share
    );
    assert!(
        (median - 2.8).abs() <= 0.3,
        "median absolute error {median}"
    );
    assert!(long_share > 0.6, "biased long: {long_share}");
}

// ---------------------------------------------------------------- protocol

/// A hand-painted face and a colour table: the protocol tests need no renderer.
fn painted() -> (Scene, HashMap<Rgb, u32>, RgbImage) {
    let scene = chair_room(true);
    let colours: HashMap<Rgb, u32> = scene.objects.iter().map(|o| (o.colour, o.id)).collect();
    let (w, h) = (128u32, 128u32);
    let mut rgb = vec![128u8; (w * h * 3) as usize];
    for (o, [x0, y0, x1, y1]) in scene.objects.iter().zip([
        [4u32, 40, 20, 90],
        [30, 50, 50, 100],
        [60, 30, 100, 110],
        [105, 90, 125, 120],
    ]) {
        for y in y0..y1 {
            for x in x0..x1 {
                let i = ((y * w + x) * 3) as usize;
                rgb[i..i + 3].copy_from_slice(&[o.colour.0, o.colour.1, o.colour.2]);
            }
        }
    }
    (
        scene,
        colours,
        RgbImage {
            width: w,
            height: h,
            rgb,
        },
    )
}

fn painted_vlm(params: VlmParams) -> (SimVlm, RgbImage) {
    let (scene, colours, img) = painted();
    let vlm = SimVlm::start_with_colours(scene, params, Box::new(colours)).expect("start");
    (vlm, img)
}

fn error_message(body: &str) -> String {
    let v: Value = serde_json::from_str(body).expect("JSON error body");
    assert_eq!(v["error"]["type"], "invalid_request_error", "{body}");
    v["error"]["message"].as_str().expect("message").to_owned()
}

#[test]
fn serves_on_an_ephemeral_loopback_port() {
    let (vlm, img) = painted_vlm(VlmParams::exact());
    assert!(vlm.addr().ip().is_loopback());
    assert_ne!(vlm.addr().port(), 0);
    assert_eq!(
        vlm.base_url(),
        format!("http://127.0.0.1:{}/v1", vlm.addr().port())
    );
    let (status, body) = http(vlm.addr(), "GET", "/v1/models", b"");
    assert_eq!(status, 200);
    assert!(body.contains("sim-vlm"));
    assert_eq!(ground(&vlm, "the chair", &img).boxes.len(), 3);
    let addr = vlm.addr();
    vlm.shutdown();
    // tiny_http's accept thread closes the listener just after the server is dropped.
    let closed = (0..100).any(|_| {
        std::thread::sleep(std::time::Duration::from_millis(20));
        TcpStream::connect(addr).is_err()
    });
    assert!(closed, "still listening after shutdown");
}

#[test]
fn jpeg_is_refused_with_400_naming_png() {
    let (vlm, img) = painted_vlm(VlmParams::default());
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new(&mut jpeg)
        .encode(
            &img.rgb,
            img.width,
            img.height,
            image::ExtendedColorType::Rgb8,
        )
        .expect("encode JPEG");
    use base64::Engine;
    let b64 = base64::engine::general_purpose::STANDARD.encode(&jpeg);
    for url in [
        format!("data:image/jpeg;base64,{b64}"),
        // Mislabelled: the magic bytes give it away.
        format!("data:image/png;base64,{b64}"),
    ] {
        let body = request_body("the chair", &url, img.width, img.height);
        let (status, text) = http(vlm.addr(), "POST", "/v1/chat/completions", body.as_bytes());
        assert_eq!(status, 400, "{text}");
        assert!(error_message(&text).contains("PNG"), "{text}");
    }
}

#[test]
fn malformed_requests_are_400_and_unknown_paths_404() {
    let (vlm, img) = painted_vlm(VlmParams::default());
    let url = png_data_url(&img).expect("PNG");
    let no_phrase = json!({"messages": [{"role": "user", "content": [
        {"type": "text", "text": "what is this?"},
        {"type": "image_url", "image_url": {"url": url}}]}]})
    .to_string();
    let no_image = json!({"messages": [{"role": "user", "content": "Phrase: chair"}]}).to_string();
    let two_images = json!({"messages": [{"role": "user", "content": [
        {"type": "text", "text": "Phrase: chair"},
        {"type": "image_url", "image_url": {"url": url}},
        {"type": "image_url", "image_url": {"url": url}}]}]})
    .to_string();
    for body in [
        "\u{1}garbage{{".to_string(),
        String::new(),
        "{\"messages\": 3}".to_string(),
        no_phrase,
        no_image,
        two_images,
        request_body("the chair", "data:image/png;base64,!!!!", 1, 1),
        request_body("the chair", "data:image/png;base64,iVBORw0KGgoAAAA=", 1, 1),
    ] {
        let (status, text) = http(vlm.addr(), "POST", "/v1/chat/completions", body.as_bytes());
        assert_eq!(status, 400, "{body:.80}: {text}");
        assert!(!error_message(&text).is_empty());
    }
    let (status, text) = http(vlm.addr(), "POST", "/v1/nothing", b"{}");
    assert_eq!(status, 404, "{text}");
    error_message(&text);
    assert_eq!(http(vlm.addr(), "GET", "/", b"").0, 404);
    assert_eq!(http(vlm.addr(), "GET", "/v1/chat/completions", b"").0, 405);
}

#[test]
fn same_request_twice_gives_the_identical_answer() {
    let (vlm, img) = painted_vlm(VlmParams::default());
    let url = png_data_url(&img).expect("PNG");
    let body = request_body("the chair", &url, img.width, img.height);
    let first = http(vlm.addr(), "POST", "/v1/chat/completions", body.as_bytes());
    let second = http(vlm.addr(), "POST", "/v1/chat/completions", body.as_bytes());
    assert_eq!(first.0, 200);
    assert_eq!(first, second);
    // A fresh server with the same scene and seed answers the same bytes too.
    let (again, _) = painted_vlm(VlmParams::default());
    assert_eq!(
        http(
            again.addr(),
            "POST",
            "/v1/chat/completions",
            body.as_bytes()
        ),
        first
    );
}

#[test]
fn sim_vlm_command_prints_its_base_url_on_stderr() {
    use std::io::BufRead;
    let dir = std::env::temp_dir().join(format!("sim_vlm_cli_{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("chair_room.json");
    std::fs::write(
        &path,
        serde_json::to_string(&chair_room(true)).expect("scene JSON"),
    )
    .expect("write scene");
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_embodied-nav-mcp"))
        .args(["sim", "vlm", "--scene"])
        .arg(&path)
        .env("RUST_LOG", "warn")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    let mut line = String::new();
    let stderr = child.stderr.take().expect("stderr");
    std::io::BufReader::new(stderr)
        .read_line(&mut line)
        .expect("read stderr");
    let url = line.trim();
    let addr: SocketAddr = url
        .strip_prefix("http://")
        .and_then(|r| r.strip_suffix("/v1"))
        .and_then(|a| a.parse().ok())
        .unwrap_or_else(|| panic!("not a base URL: {line:?}"));
    assert!(addr.ip().is_loopback());
    let (status, body) = http(addr, "GET", "/v1/models", b"");
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(status, 200, "{body}");
}
