//! The simulated VLM: an OpenAI-compatible chat-completions server on 127.0.0.1 that grounds a
//! phrase in one camera face and answers in the box format of [`crate::contract::vlm`].
//!
//! It reads **only the pixels it is sent** (a gnomonic face resampled from the rendered panorama):
//! exact palette colours decode to object ids ([`look`]), so occlusion and distance come from the
//! renderer; the phrase's head noun, colour and size words pick among the visible objects
//! ([`phrase`]); seeded imperfections and a model-style, long-biased `distance_m` make it behave like
//! a model rather than an oracle ([`model`]). The wire format is [`wire`].
//!
//! - `POST /v1/chat/completions` (also `/chat/completions`): messages whose `content` is a string or
//!   `text` / `image_url` parts; exactly one `data:image/png;base64,...` image; the phrase is the
//!   prompt's `Phrase: ` line ([`crate::contract::vlm::grounding_prompt`]). The answer is a
//!   `chat.completion` whose `choices[0].message.content` is the JSON box answer.
//! - `GET /v1/models` lists the one model, `sim-vlm`.
//! - JPEG, malformed bodies, missing phrase or image: 400 with an OpenAI-style error body; unknown
//!   paths 404; a known path with the wrong method 405.
//!
//! The server binds `127.0.0.1:0` (an ephemeral loopback port, never any other address) and
//! answers on one thread, one request at a time; answers are deterministic (no clock, seeded).
//!
//! ```no_run
//! use embodied_nav_mcp::sim::{scene_io, vlm::{SimVlm, VlmParams}};
//! let scene = scene_io::load_scene("fixtures/scenes/living_room.json".as_ref())?;
//! let vlm = SimVlm::start(scene, VlmParams::default())?;
//! println!("OPENAI_BASE_URL={}", vlm.base_url());
//! vlm.shutdown();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod look;
pub mod model;
pub mod phrase;
pub mod wire;

use std::io::Read;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

use tiny_http::{Header, Method, Request, Response};

use crate::contract::vlm::phrase_of_prompt;

use super::palette::Palette;
use super::scene::Scene;

pub use look::{ObjectColours, RgbImage, Sighting};
pub use model::{VlmModel, VlmParams};

/// The model name the server reports and echoes when a request names none.
pub const MODEL_NAME: &str = "sim-vlm";

/// How often the serving thread looks at the stop flag while idle. Only shutdown latency depends on
/// it; answers never do.
const STOP_POLL: Duration = Duration::from_millis(100);

/// Why the server could not start.
#[derive(Debug, thiserror::Error)]
pub enum VlmError {
    #[error("cannot bind 127.0.0.1:0: {0}")]
    Bind(String),
    #[error("the server reports no IP address")]
    NoAddress,
    #[error("cannot start the serving thread: {0}")]
    Thread(#[from] std::io::Error),
}

/// A running simulated VLM. Dropping it (or [`SimVlm::shutdown`]) stops the server and joins its
/// thread.
pub struct SimVlm {
    addr: SocketAddr,
    server: Arc<tiny_http::Server>,
    stop: Arc<AtomicBool>,
    worker: Option<JoinHandle<()>>,
}

impl SimVlm {
    /// Serve `scene`, decoding pixels with the renderer's palette for it.
    pub fn start(scene: Scene, params: VlmParams) -> Result<SimVlm, VlmError> {
        let palette = Palette::new(&scene);
        Self::start_with_colours(scene, params, Box::new(palette))
    }

    /// Serve `scene`, decoding pixels with `colours` (a palette, or any colour table in tests).
    pub fn start_with_colours(
        scene: Scene,
        params: VlmParams,
        colours: Box<dyn ObjectColours>,
    ) -> Result<SimVlm, VlmError> {
        let server =
            tiny_http::Server::http("127.0.0.1:0").map_err(|e| VlmError::Bind(e.to_string()))?;
        let addr = server.server_addr().to_ip().ok_or(VlmError::NoAddress)?;
        let server = Arc::new(server);
        let stop = Arc::new(AtomicBool::new(false));
        let model = VlmModel::new(&scene, params, colours);
        let worker = {
            let (server, stop) = (Arc::clone(&server), Arc::clone(&stop));
            std::thread::Builder::new()
                .name("sim-vlm".into())
                .spawn(move || serve(&server, &stop, &model))?
        };
        tracing::info!(%addr, scene = %scene.name, "sim VLM listening");
        Ok(SimVlm {
            addr,
            server,
            stop,
            worker: Some(worker),
        })
    }

    /// The loopback address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The OpenAI base URL: `http://127.0.0.1:PORT/v1`.
    pub fn base_url(&self) -> String {
        format!("http://{}/v1", self.addr)
    }

    /// Stop serving and join the thread.
    pub fn shutdown(mut self) {
        self.stop_and_join();
    }

    /// Block until the server stops (it stops only when shut down from another thread or the
    /// process ends): what `sim vlm` does.
    pub fn wait(mut self) {
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }

    fn stop_and_join(&mut self) {
        self.stop.store(true, Ordering::SeqCst);
        self.server.unblock();
        if let Some(w) = self.worker.take()
            && w.join().is_err()
        {
            tracing::error!("the sim VLM thread panicked");
        }
    }
}

impl Drop for SimVlm {
    fn drop(&mut self) {
        self.stop_and_join();
    }
}

fn serve(server: &tiny_http::Server, stop: &AtomicBool, model: &VlmModel) {
    while !stop.load(Ordering::SeqCst) {
        match server.recv_timeout(STOP_POLL) {
            Ok(Some(rq)) => {
                let (status, body) = route(rq.method(), rq.url(), model, rq.body_length());
                respond(rq, status, body, model);
            }
            Ok(None) => {}
            Err(e) => tracing::debug!(error = %e, "sim VLM receive"),
        }
    }
}

/// Decide the status before the body is read, for what can be decided from the head alone.
fn route(
    method: &Method,
    url: &str,
    model: &VlmModel,
    body_length: Option<usize>,
) -> (u16, Option<String>) {
    let path = url.split('?').next().unwrap_or("");
    match (path, method) {
        ("/v1/chat/completions" | "/chat/completions", Method::Post) => {
            if body_length.is_some_and(|n| n > model.params().max_body_bytes) {
                (413, Some(too_large(model)))
            } else {
                (200, None)
            }
        }
        ("/v1/chat/completions" | "/chat/completions", _) => (
            405,
            Some(wire::error_body(
                "use POST for /v1/chat/completions",
                "invalid_request_error",
                "method_not_allowed",
            )),
        ),
        ("/v1/models" | "/models", Method::Get) => (
            200,
            Some(
                serde_json::json!({"object": "list", "data": [{
                    "id": MODEL_NAME, "object": "model", "created": 0,
                    "owned_by": "embodied-nav-mcp"
                }]})
                .to_string(),
            ),
        ),
        _ => (
            404,
            Some(wire::error_body(
                &format!("unknown path {path}: this server answers POST /v1/chat/completions"),
                "invalid_request_error",
                "unknown_url",
            )),
        ),
    }
}

fn too_large(model: &VlmModel) -> String {
    wire::error_body(
        &format!("request body over {} bytes", model.params().max_body_bytes),
        "invalid_request_error",
        "request_too_large",
    )
}

fn respond(mut rq: Request, status: u16, body: Option<String>, model: &VlmModel) {
    let (status, body) = match body {
        Some(b) => (status, b),
        None => {
            let limit = model.params().max_body_bytes;
            let mut bytes = Vec::new();
            match rq
                .as_reader()
                .take(limit as u64 + 1)
                .read_to_end(&mut bytes)
            {
                Ok(_) if bytes.len() > limit => (413, too_large(model)),
                Ok(_) => complete(&bytes, model),
                Err(e) => (
                    400,
                    wire::error_body(
                        &format!("cannot read the body: {e}"),
                        "invalid_request_error",
                        "unreadable_body",
                    ),
                ),
            }
        }
    };
    let response = Response::from_string(body)
        .with_status_code(status)
        .with_header(json_header());
    if let Err(e) = rq.respond(response) {
        tracing::debug!(error = %e, "sim VLM client went away");
    }
}

/// Answer one chat-completions body: (status, body).
pub fn complete(body: &[u8], model: &VlmModel) -> (u16, String) {
    let req = match wire::parse_request(body) {
        Ok(r) => r,
        Err(e) => {
            tracing::debug!(error = %e, "sim VLM refused a request");
            return (
                400,
                wire::error_body(&e.to_string(), "invalid_request_error", e.code()),
            );
        }
    };
    let Some(phrase) = phrase_of_prompt(&req.text) else {
        return (
            400,
            wire::error_body(
                &format!(
                    "the prompt has no '{}' line; send the prompt of contract::vlm::grounding_prompt",
                    crate::contract::vlm::PHRASE_MARKER.trim_end()
                ),
                "invalid_request_error",
                "missing_phrase",
            ),
        );
    };
    let answer = model.answer(phrase, &req.image);
    let content = serde_json::to_string(&answer).unwrap_or_else(|_| "{\"boxes\":[]}".into());
    let id = model::request_seed(model.params().seed, &req.image, phrase);
    tracing::debug!(phrase, boxes = answer.boxes.len(), "sim VLM answered");
    (
        200,
        wire::completion_body(id, req.model.as_deref().unwrap_or(MODEL_NAME), &content),
    )
}

fn json_header() -> Header {
    // A constant, well-formed header: from_bytes cannot fail on it.
    Header::from_bytes(&b"Content-Type"[..], &b"application/json"[..])
        .unwrap_or_else(|_| unreachable!("constant header"))
}

/// Arguments of `sim vlm`.
#[derive(clap::Args, Debug)]
pub struct VlmArgs {
    /// Scene JSON or challenge object_list.txt.
    #[arg(long)]
    pub scene: std::path::PathBuf,
    /// Seed of the imperfections.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Turn every imperfection off (exact boxes and the plain apparent-size distance).
    #[arg(long)]
    pub exact: bool,
    /// Field of view of the faces clients send, degrees.
    #[arg(long, default_value_t = 90.0)]
    pub face_fov_deg: f64,
}

/// `sim vlm`: serve until the process is stopped; the base URL goes to stderr.
pub fn run(args: &VlmArgs) -> anyhow::Result<()> {
    let scene = super::scene_io::load_scene(&args.scene)?;
    let params = VlmParams {
        seed: args.seed,
        imperfections: !args.exact,
        face_fov_rad: args.face_fov_deg.to_radians(),
        ..VlmParams::default()
    };
    let vlm = SimVlm::start(scene, params)?;
    eprintln!("{}", vlm.base_url());
    vlm.wait();
    Ok(())
}
