//! `NavServer`: the rmcp `ServerHandler`. Tool calls are dispatched by name; arguments are parsed
//! here (never by the SDK, so a bad argument is an `isError` result); the session behind one async
//! mutex serialises everything that touches the robot.

use std::sync::Arc;

use base64::Engine;
use rmcp::model::{
    CallToolRequestParams, CallToolResponse, CallToolResult, ContentBlock, GetPromptRequestParams,
    GetPromptResponse, GetPromptResult, Implementation, ListPromptsResult, ListResourcesResult,
    ListToolsResult, PaginatedRequestParams, Prompt, PromptArgument, PromptMessage,
    ReadResourceRequestParams, ReadResourceResponse, ReadResourceResult, Resource,
    ResourceContents, Role, ServerCapabilities, ServerConfig,
};
use rmcp::service::RequestContext;
use rmcp::{ErrorData as McpError, RoleServer, ServerHandler};
use serde::Serialize;
use serde_json::json;
use tokio::sync::Mutex;

use crate::mcp::session::NoControl;
use crate::perception::faces::thumbnail_jpeg;
use crate::perception::grounder::Grounder;
use crate::world::comparative::Extreme;

use super::args::{
    self, BetweenArgs, ComparativeArgs, DriveToArgs, ExploreArgs, OrbitArgs, PhraseArgs,
    PublishArgs, PublishMode,
};
use super::refusal::Refusal;
use super::session::Session;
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
    session: Arc<Mutex<Session>>,
    grounder: Arc<dyn Grounder>,
    question: Option<String>,
}

impl NavServer {
    pub fn new(session: Session, grounder: Arc<dyn Grounder>, question: Option<String>) -> Self {
        Self {
            session: Arc::new(Mutex::new(session)),
            grounder,
            question,
        }
    }

    /// The session, for shutdown handling (hold position) and tests.
    pub fn session(&self) -> Arc<Mutex<Session>> {
        self.session.clone()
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
    ) -> Result<CallToolResult, Refusal> {
        let usage = tools::usage(name);
        let mut session = self.session.lock().await;
        let (result, body) = match name {
            "ground" => {
                let a: PhraseArgs = args::parse(name, arguments, usage)?;
                let phrase = a.phrase.validated()?.to_string();
                let out = session.ground(&phrase, self.grounder.as_ref()).await?;
                let mut r = Self::ok(&out.result);
                if session.config.output.attach_images {
                    attach_face(&mut r, out.face.as_ref(), &session.config);
                }
                let body = serde_json::to_value(&out.result).unwrap_or_default();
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
                let out =
                    tokio::task::block_in_place(|| session.comparative(&c, &a.anchor.0, which))?;
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "between" => {
                let a: BetweenArgs = args::parse(name, arguments, usage)?;
                let out = session.between(&a.a.0, &a.b.0)?;
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "drive_to" => {
                let a: DriveToArgs = args::parse(name, arguments, usage)?;
                let avoid: Vec<String> = a.avoid.into_iter().map(|h| h.0).collect();
                let out = tokio::task::block_in_place(|| {
                    session.drive_to(&a.handle.0, &avoid, &mut NoControl)
                })?;
                let mut r = Self::ok(&out);
                if session.config.output.attach_images {
                    // The view after the move, so the model sees where it arrived.
                    let face = session.forward_face();
                    attach_face(&mut r, face.as_ref(), &session.config);
                }
                (r, serde_json::to_value(&out).unwrap_or_default())
            }
            "publish" => {
                let a: PublishArgs = args::parse(name, arguments, usage)?;
                let handles: Vec<String> = a.handles.into_iter().map(|h| h.0).collect();
                let out = match a.mode {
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
                        session.publish_object(&handles[0])?
                    }
                    PublishMode::Count => session.publish_count(&handles)?,
                };
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "expand_vocab" => {
                let a: PhraseArgs = args::parse(name, arguments, usage)?;
                let phrase = a.phrase.validated()?.to_string();
                let out = tokio::task::block_in_place(|| session.expand_vocab(&phrase))?;
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "verify_present" => {
                let a: PhraseArgs = args::parse(name, arguments, usage)?;
                let phrase = a.phrase.validated()?.to_string();
                let out = tokio::task::block_in_place(|| session.verify_present(&phrase))?;
                (
                    Self::ok(&out),
                    serde_json::to_value(&out).unwrap_or_default(),
                )
            }
            "explore" => {
                let _: ExploreArgs = args::parse(name, arguments, usage)?;
                return Err(Refusal::not_built(
                    name,
                    "Use ground, then drive_to an object or passage you found, and ground again from there.",
                ));
            }
            "orbit" => {
                let _: OrbitArgs = args::parse(name, arguments, usage)?;
                return Err(Refusal::not_built(
                    name,
                    "Use drive_to on the object, then ground it again from the new side.",
                ));
            }
            _ => unreachable!("dispatch is only called with a listed tool name"),
        };
        session.trace("result", json!({ "tool": name, "result": body }));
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
        _context: RequestContext<RoleServer>,
    ) -> Result<CallToolResponse, McpError> {
        let name = request.name.to_string();
        if !tools::TOOL_NAMES.contains(&name.as_str()) {
            return Err(McpError::invalid_params(
                format!("unknown tool '{name}'"),
                None,
            ));
        }
        {
            let mut s = self.session.lock().await;
            s.trace(
                "call",
                json!({ "tool": name, "arguments": request.arguments }),
            );
        }
        let result = match self.dispatch(&name, request.arguments.as_ref()).await {
            Ok(r) => r,
            Err(refusal) => {
                let mut s = self.session.lock().await;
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
                ResourceContents::text(self.question.clone().unwrap_or_default(), uri)
            }
            "nav://graph" => {
                let s = self.session.lock().await;
                ResourceContents::text(s.graph_json().to_string(), uri)
                    .with_mime_type("application/json")
            }
            "nav://panorama" => {
                let s = self.session.lock().await;
                let Some(img) = &s.world.image else {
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
            .or_else(|| self.question.clone())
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
