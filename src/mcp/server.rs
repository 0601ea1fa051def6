//! `NavServer`: the rmcp `ServerHandler`. Tool calls are dispatched by name; arguments are parsed
//! here (never by the SDK, so a bad argument is an `isError` result); the navigator behind one async
//! mutex serialises everything that touches the robot. Outcomes are shaped by `results.rs`, core
//! errors become refusals through `refusal.rs`.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use base64::Engine;
use rmcp::model::{
    CallToolRequestParams, CallToolResponse, CallToolResult, ContentBlock, GetPromptRequestParams,
    GetPromptResponse, GetPromptResult, Implementation, ListPromptsResult, ListResourcesResult,
    ListToolsResult, PaginatedRequestParams, Prompt, PromptArgument, PromptMessage,
    ReadResourceRequestParams, ReadResourceResponse, ReadResourceResult, Resource,
    ResourceContents, Role, ServerCapabilities, ServerConfig,
};
use rmcp::model::{ProgressNotificationParam, ProgressToken};
use rmcp::service::{Peer, RequestContext};
use rmcp::{ErrorData as McpError, RoleServer, ServerHandler};
use serde::Serialize;
use serde_json::json;
use tokio::sync::Mutex;

use crate::nav::{DriveControl, Navigator};
use crate::perception::faces::thumbnail_jpeg;
use crate::perception::grounder::Grounder;
use crate::world::comparative::Extreme;

use super::args::{
    self, BetweenArgs, ComparativeArgs, DriveToArgs, ExploreArgs, OrbitArgs, PhraseArgs,
    PublishArgs, PublishMode,
};
use super::refusal::Refusal;
use super::results::{
    BetweenResult, ComparativeResult, DriveResult, ExploreResult, GroundResult, OrbitResult,
    PublishResult, VerifyResult, VocabResult, graph_json, status_json,
};
use super::tools;

/// What the server teaches a model at initialisation.
pub const INSTRUCTIONS: &str = "You control a mobile robot through these tools. The rule: you propose semantics, geometry decides metrics. \
Every argument is a phrase (plain words naming an object) or a handle this server returned (obj_N, psg_N); never a number. \
Usual sequence: expand_vocab for each object class in the question; ground a phrase to get handles of what the camera sees (measured by the lidar); \
resolve relations with nearest / farthest / between over those handles; drive_to a handle to move (the server picks the waypoint); \
ground again after moving; explore when nothing matches; publish the answer (one object handle, or handles with mode count for 'how many'). \
Refusals are results with a code and a hint: follow the hint.";

/// The server.
#[derive(Clone)]
pub struct NavServer {
    navigator: Arc<Mutex<Navigator>>,
    grounder: Arc<dyn Grounder>,
    /// The question: `serve --question`, or the newest text the platform delivered
    /// (`/challenge_question` on ROS).
    question: Arc<std::sync::Mutex<Option<String>>>,
    /// Set when stdin closes or SIGTERM arrives: a running motion call stops the robot and returns.
    shutdown: Arc<AtomicBool>,
}

/// The [`DriveControl`] of one MCP request: its cancellation token (and the server's shutdown
/// flag), and progress notifications when the request carries a `progressToken`: monotone, and at
/// most one per `interval` of wall time. Notifications go through one forwarding task, in order.
struct RequestControl {
    /// The request's cancellation token, asked.
    ct_cancelled: Box<dyn Fn() -> bool + Send>,
    shutdown: Arc<AtomicBool>,
    progress: Option<(
        ProgressToken,
        tokio::sync::mpsc::UnboundedSender<ProgressNotificationParam>,
    )>,
    interval: Duration,
    last_sent: Option<Instant>,
    last_done: f64,
}

impl RequestControl {
    fn new(
        context: &RequestContext<RoleServer>,
        shutdown: Arc<AtomicBool>,
        interval_s: f64,
    ) -> Self {
        let progress = context.meta.get_progress_token().map(|token| {
            let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<ProgressNotificationParam>();
            let peer: Peer<RoleServer> = context.peer.clone();
            tokio::spawn(async move {
                while let Some(p) = rx.recv().await {
                    if let Err(e) = peer.notify_progress(p).await {
                        tracing::debug!(error = %e, "progress notification not sent");
                    }
                }
            });
            (token, tx)
        });
        let ct = context.ct.clone();
        Self {
            ct_cancelled: Box::new(move || ct.is_cancelled()),
            shutdown,
            progress,
            interval: Duration::from_secs_f64(interval_s.max(0.0)),
            last_sent: None,
            last_done: f64::NEG_INFINITY,
        }
    }
}

impl DriveControl for RequestControl {
    fn cancelled(&self) -> bool {
        (self.ct_cancelled)() || self.shutdown.load(Ordering::SeqCst)
    }
    fn progress(&mut self, done: f64, total: Option<f64>, message: &str) {
        let Some((token, tx)) = &self.progress else {
            return;
        };
        if !done.is_finite() || done <= self.last_done {
            return;
        }
        if self.last_sent.is_some_and(|t| t.elapsed() < self.interval) {
            return;
        }
        self.last_sent = Some(Instant::now());
        self.last_done = done;
        let mut p = ProgressNotificationParam::new(token.clone(), done);
        if let Some(t) = total.filter(|t| t.is_finite()) {
            p = p.with_total(t.max(done));
        }
        p.message = Some(message.to_string());
        let _ = tx.send(p);
    }
}

impl NavServer {
    pub fn new(
        navigator: Navigator,
        grounder: Arc<dyn Grounder>,
        question: Option<String>,
    ) -> Self {
        Self {
            navigator: Arc::new(Mutex::new(navigator)),
            grounder,
            question: Arc::new(std::sync::Mutex::new(question)),
            shutdown: Arc::new(AtomicBool::new(false)),
        }
    }

    /// The flag serve_stdio raises at stdin EOF or SIGTERM; motion calls see it and hold position.
    pub fn shutdown_flag(&self) -> Arc<AtomicBool> {
        self.shutdown.clone()
    }

    /// The navigator, for shutdown handling (hold position) and tests.
    pub fn navigator(&self) -> Arc<Mutex<Navigator>> {
        self.navigator.clone()
    }

    /// The question as the server holds it now.
    pub fn question(&self) -> Option<String> {
        self.question.lock().map(|q| q.clone()).unwrap_or_default()
    }

    /// Take a new question from the platform, if one came.
    fn poll_question(&self, nav: &mut Navigator) -> Result<(), Refusal> {
        if let Some(text) = nav.poll_question()? {
            tracing::info!(question = %text, "a new question arrived from the platform");
            if let Ok(mut q) = self.question.lock() {
                *q = Some(text);
            }
        }
        Ok(())
    }

    fn ok<T: Serialize>(value: &T) -> CallToolResult {
        let v = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
        let mut r = CallToolResult::structured(v.clone());
        // The text copy: compact JSON a model reads as easily as the structure.
        r.content = vec![ContentBlock::text(v.to_string())];
        r
    }

    async fn dispatch(
        &self,
        name: &str,
        arguments: Option<&serde_json::Map<String, serde_json::Value>>,
        context: &RequestContext<RoleServer>,
    ) -> Result<CallToolResult, Refusal> {
        let usage = tools::usage(name);
        let mut nav = self.navigator.lock().await;
        // A question the platform delivered starts a new question before the call is served.
        self.poll_question(&mut nav)?;
        // The model's latency, in platform time (simulation), then the question's clock.
        tokio::task::block_in_place(|| nav.charge_think_time());
        if name != "publish" {
            nav.check_question_budget()?;
        }
        if matches!(name, "drive_to" | "explore" | "orbit") {
            nav.check_navigation_cutoff()?;
        }
        let mut ctl = RequestControl::new(
            context,
            self.shutdown.clone(),
            nav.config().budget.progress_interval_s,
        );
        let (result, body) = match name {
            "ground" => {
                let a: PhraseArgs = args::parse(name, arguments, usage)?;
                let phrase = a.phrase.validated()?.to_string();
                nav.note_phrase(&phrase);
                let out = nav.ground(&phrase, self.grounder.as_ref()).await?;
                let result = GroundResult::from(&out);
                let mut r = Self::ok(&result);
                if nav.config().output.attach_images {
                    attach_face(&mut r, out.face.as_ref(), nav.config());
                }
                let body = serde_json::to_value(&result).unwrap_or_default();
                (r, body)
            }
            "nearest" | "farthest" => {
                let a: ComparativeArgs = args::parse(name, arguments, usage)?;
                let which = if name == "nearest" {
                    Extreme::Nearest
                } else {
                    Extreme::Farthest
                };
                let c: Vec<String> = a.candidates.into_iter().map(|h| h.0).collect();
                let out = ComparativeResult::from(&tokio::task::block_in_place(|| {
                    nav.comparative(&c, &a.anchor.0, which)
                })?);
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "between" => {
                let a: BetweenArgs = args::parse(name, arguments, usage)?;
                let out = BetweenResult::from(&nav.between(&a.a.0, &a.b.0)?);
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "drive_to" => {
                let a: DriveToArgs = args::parse(name, arguments, usage)?;
                let avoid: Vec<String> = a.avoid.into_iter().map(|h| h.0).collect();
                let out = DriveResult::from(&tokio::task::block_in_place(|| {
                    nav.drive_to(&a.handle.0, &avoid, &mut ctl)
                })?);
                let mut r = Self::ok(&out);
                if nav.config().output.attach_images {
                    // The view after the move, so the model sees where it arrived.
                    let face = nav.forward_face();
                    attach_face(&mut r, face.as_ref(), nav.config());
                }
                (r, serde_json::to_value(&out).unwrap_or_default())
            }
            "publish" => {
                let a: PublishArgs = args::parse(name, arguments, usage)?;
                let handles: Vec<String> = a.handles.into_iter().map(|h| h.0).collect();
                let published = match a.mode {
                    PublishMode::Object => {
                        if handles.len() != 1 {
                            return Err(Refusal::new(
                                "one_handle_needed",
                                format!(
                                    "mode object publishes exactly one object; {} handles were given",
                                    handles.len()
                                ),
                                "Pass the single answer handle, or use mode count to publish how many objects there are.",
                            ));
                        }
                        nav.publish_object(&handles[0])?
                    }
                    PublishMode::Count => nav.publish_count(&handles)?,
                };
                let out = PublishResult::from(&published);
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "expand_vocab" => {
                let a: PhraseArgs = args::parse(name, arguments, usage)?;
                let phrase = a.phrase.validated()?.to_string();
                let out =
                    VocabResult::from(&tokio::task::block_in_place(|| nav.expand_vocab(&phrase))?);
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "verify_present" => {
                let a: PhraseArgs = args::parse(name, arguments, usage)?;
                let phrase = a.phrase.validated()?.to_string();
                let out = VerifyResult::from(&tokio::task::block_in_place(|| {
                    nav.verify_present(&phrase)
                })?);
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "explore" => {
                let a: ExploreArgs = args::parse(name, arguments, usage)?;
                let avoid: Vec<String> = a.avoid.into_iter().map(|h| h.0).collect();
                let out = ExploreResult::from(&tokio::task::block_in_place(|| {
                    nav.explore(&avoid, &mut ctl)
                })?);
                let mut r = Self::ok(&out);
                if nav.config().output.attach_images {
                    let face = nav.forward_face();
                    attach_face(&mut r, face.as_ref(), nav.config());
                }
                (r, serde_json::to_value(&out).unwrap_or_default())
            }
            "orbit" => {
                let a: OrbitArgs = args::parse(name, arguments, usage)?;
                let out = OrbitResult::from(
                    &nav.orbit(&a.handle.0, Some(self.grounder.as_ref()), &mut ctl)
                        .await?,
                );
                let mut r = Self::ok(&out);
                if nav.config().output.attach_images {
                    let face = nav.forward_face();
                    attach_face(&mut r, face.as_ref(), nav.config());
                }
                (r, serde_json::to_value(&out).unwrap_or_default())
            }
            _ => unreachable!("dispatch is only called with a listed tool name"),
        };
        nav.trace("result", json!({ "tool": name, "result": body }));
        Ok(result)
    }
}

/// Attach a camera face, downscaled, as image content.
fn attach_face(
    r: &mut CallToolResult,
    face: Option<&crate::perception::faces::Face>,
    config: &crate::config::Config,
) {
    let o = &config.output;
    if let Some(jpeg) =
        face.and_then(|f| thumbnail_jpeg(f, o.thumbnail_px, o.thumbnail_jpeg_quality).ok())
    {
        r.content.push(ContentBlock::image(
            base64::engine::general_purpose::STANDARD.encode(jpeg),
            "image/jpeg",
        ));
    }
}

impl ServerHandler for NavServer {
    fn get_info(&self) -> ServerConfig {
        ServerConfig::new(
            ServerCapabilities::builder()
                .enable_tools()
                .enable_resources()
                .enable_prompts()
                .build(),
        )
        .with_server_info(Implementation::new(
            "embodied-nav-mcp",
            env!("CARGO_PKG_VERSION"),
        ))
        .with_instructions(INSTRUCTIONS)
    }

    async fn list_tools(
        &self,
        _request: Option<PaginatedRequestParams>,
        _context: RequestContext<RoleServer>,
    ) -> Result<ListToolsResult, McpError> {
        Ok(ListToolsResult::with_all_items(tools::all()))
    }

    async fn call_tool(
        &self,
        request: CallToolRequestParams,
        context: RequestContext<RoleServer>,
    ) -> Result<CallToolResponse, McpError> {
        let name = request.name.to_string();
        if !tools::TOOL_NAMES.contains(&name.as_str()) {
            return Err(McpError::invalid_params(
                format!("unknown tool '{name}'"),
                None,
            ));
        }
        {
            let mut s = self.navigator.lock().await;
            s.trace(
                "call",
                json!({ "tool": name, "arguments": request.arguments }),
            );
        }
        let result = match self
            .dispatch(&name, request.arguments.as_ref(), &context)
            .await
        {
            Ok(r) => r,
            Err(refusal) => {
                let mut s = self.navigator.lock().await;
                s.trace("refusal", json!({ "tool": name, "refusal": refusal }));
                refusal.into_result()
            }
        };
        Ok(result.into())
    }

    async fn list_resources(
        &self,
        _request: Option<PaginatedRequestParams>,
        _context: RequestContext<RoleServer>,
    ) -> Result<ListResourcesResult, McpError> {
        let r = |uri: &str, name: &str, desc: &str, mime: &str| -> Resource {
            Resource::new(uri, name)
                .with_description(desc)
                .with_mime_type(mime)
        };
        Ok(ListResourcesResult::with_all_items(vec![
            r(
                "nav://question",
                "question",
                "The question or instruction this session answers.",
                "text/plain",
            ),
            r(
                "nav://graph",
                "graph",
                "Every object record the server holds (handles, labels, boxes) and the passages.",
                "application/json",
            ),
            r(
                "nav://status",
                "status",
                "The platform's health: platform time, whether it is a recording, and per topic the messages received, their rate, the newest one's age and the drops by reason.",
                "application/json",
            ),
            r(
                "nav://panorama",
                "panorama",
                "The latest 360 camera image (PNG).",
                "image/png",
            ),
        ]))
    }

    async fn read_resource(
        &self,
        request: ReadResourceRequestParams,
        _context: RequestContext<RoleServer>,
    ) -> Result<ReadResourceResponse, McpError> {
        let uri = request.uri.as_str();
        let contents = match uri {
            "nav://question" => {
                let mut nav = self.navigator.lock().await;
                if let Err(e) = self.poll_question(&mut nav) {
                    tracing::warn!(error = ?e, "a new question could not begin");
                }
                ResourceContents::text(self.question().unwrap_or_default(), uri)
            }
            "nav://status" => {
                let mut nav = self.navigator.lock().await;
                if let Err(e) = self.poll_question(&mut nav) {
                    tracing::warn!(error = ?e, "a new question could not begin");
                }
                nav.sync();
                ResourceContents::text(status_json(&nav).to_string(), uri)
                    .with_mime_type("application/json")
            }
            "nav://graph" => {
                let s = self.navigator.lock().await;
                ResourceContents::text(graph_json(&s).to_string(), uri)
                    .with_mime_type("application/json")
            }
            "nav://panorama" => {
                let s = self.navigator.lock().await;
                let Some(img) = &s.world().image else {
                    return Err(McpError::resource_not_found(
                        "no camera image yet: call ground first",
                        None,
                    ));
                };
                let mut png = Vec::new();
                let buf = image::RgbImage::from_raw(
                    img.image.width,
                    img.image.height,
                    img.image.rgb.clone(),
                );
                let Some(buf) = buf else {
                    return Err(McpError::internal_error(
                        "camera image has the wrong size",
                        None,
                    ));
                };
                buf.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
                    .map_err(|e| McpError::internal_error(e.to_string(), None))?;
                ResourceContents::blob(base64::engine::general_purpose::STANDARD.encode(png), uri)
                    .with_mime_type("image/png")
            }
            _ => {
                return Err(McpError::resource_not_found(
                    format!("no resource {uri}"),
                    None,
                ));
            }
        };
        Ok(ReadResourceResult::new(vec![contents]).into())
    }

    async fn list_prompts(
        &self,
        _request: Option<PaginatedRequestParams>,
        _context: RequestContext<RoleServer>,
    ) -> Result<ListPromptsResult, McpError> {
        Ok(ListPromptsResult::with_all_items(vec![Prompt::new(
            "challenge",
            Some(
                "Frame a challenge question (numerical, object reference or instruction following) with the rule and the tool sequence.",
            ),
            Some(vec![
                PromptArgument::new("question")
                    .with_description("The question; defaults to nav://question.")
                    .with_required(false),
            ]),
        )]))
    }

    async fn get_prompt(
        &self,
        request: GetPromptRequestParams,
        _context: RequestContext<RoleServer>,
    ) -> Result<GetPromptResponse, McpError> {
        if request.name != "challenge" {
            return Err(McpError::invalid_params(
                format!("no prompt '{}'", request.name),
                None,
            ));
        }
        let q = request
            .arguments
            .as_ref()
            .and_then(|a| a.get("question"))
            .and_then(|v| v.as_str())
            .map(str::to_string)
            .or_else(|| self.question())
            .unwrap_or_default();
        let text = format!(
            "{INSTRUCTIONS}\n\nQuestion: {q}\n\nIf it asks \"how many\", publish the handles of every matching object with mode count. \
             If it asks to find an object, publish that one handle. Otherwise it is an instruction: drive_to each place in order, \
             keeping out of anything it says to avoid; the path driven is the answer."
        );
        Ok(
            GetPromptResult::new(vec![PromptMessage::new_text(Role::User, text)])
                .with_description("A challenge question framed for the tools")
                .into(),
        )
    }
}
