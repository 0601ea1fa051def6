//! The LLM agent: a tool-use loop over the Anthropic messages API or an OpenAI-compatible chat
//! completions endpoint, the same two dialects (and the same endpoint, header and key handling)
//! the server's VLM client speaks (`perception::vlm_client`).
//!
//! The model is handed the server's tools as tool definitions (less those the arm forbids), a
//! system prompt made of the server's own instructions plus the task, and the question as the
//! first user message. Every tool call it makes goes through [`AgentSession::call`] (so it is
//! recorded and the arm is enforced), and its result goes back as a tool result: the text, and the
//! images the result carries (the camera face of `ground`, the view after a drive). The loop ends
//!
//! - when the model answers without a tool call ([`Ending::Agent`]);
//! - after a `publish` the server accepts ([`Ending::Agent`]; the answer is read from the result);
//! - when the server refuses with `question_budget_spent` ([`Ending::Budget`]): the model is told,
//!   and gets one last turn in which only `publish` is offered (the server still serves it, as the
//!   platform still takes an answer);
//! - at [`LlmParams::max_turns`], or when the HTTP exchange or the server fails
//!   ([`Ending::GaveUp`] with the reason; never a panic).
//!
//! The API key is read from the variable [`LlmParams::api_key_env`] names, sent as a sensitive
//! header, and replaced by `<redacted>` wherever a server's answer echoes it into a reason.

use std::time::Duration;

use reqwest::Url;
use reqwest::header::HeaderMap;
use rmcp::model::{CallToolResult, ContentBlock, Tool};
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value, json};

use super::outcome::AgentOutcome;
use super::session::{AgentSession, refusal_code};
use crate::config::VlmDialect as Dialect;
use crate::eval::client::result_text;
use crate::eval::episode::{Answer, AnswerBox, Ending};
use crate::perception::grounder::{EXCERPT_CHARS, excerpt};
use crate::perception::vlm_client::{
    ApiKey, Failure, VlmConfig, VlmDialect, dialect_headers, is_loopback, post_json,
};

/// The refusal code that ends an episode: the question's platform-time budget is spent.
pub const BUDGET_CODE: &str = "question_budget_spent";

/// How the LLM agent reaches its model and how long it may go on. The defaults are for the
/// Anthropic API with the key in `ANTHROPIC_API_KEY`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(default, deny_unknown_fields)]
pub struct LlmParams {
    /// `anthropic` (messages) or `openai` (chat completions: OpenAI, vLLM, Ollama, llama.cpp).
    /// Default `anthropic`.
    pub dialect: Dialect,
    /// Server root: `https://api.anthropic.com` (the default; `/v1/messages` is appended) or e.g.
    /// `http://127.0.0.1:8000/v1` for an OpenAI-compatible server (`/chat/completions` is
    /// appended).
    pub base_url: String,
    /// The model asked for. Default `claude-sonnet-4-5`.
    pub model: String,
    /// Name of the environment variable holding the API key (the key itself never lives in a file
    /// or a log). Default `ANTHROPIC_API_KEY`; unset: send no key (local servers).
    pub api_key_env: Option<String>,
    /// The key itself, when the caller has it already; else it is read from `api_key_env`.
    #[serde(skip)]
    #[schemars(skip)]
    pub api_key: Option<ApiKey>,
    /// Model requests per episode before the agent gives up. 40: twice the calls the challenge's
    /// 600 s budget allows at the simulator's 30 s think time, so the budget ends an episode first.
    pub max_turns: u32,
    /// Limit on one answer's length in tokens. 4096: a turn is a few tool calls and a sentence.
    pub max_tokens: u32,
    /// Sampling temperature. 0: the most repeatable answers an API gives.
    pub temperature: f64,
    /// Limit on one HTTP attempt, connection to last body byte (s). 120: a large model with a
    /// dozen images in its context answers in tens of seconds; two minutes means it is stuck.
    pub timeout_s: f64,
    /// Retries after a timeout, a connection error, 429 or 5xx (never after another 4xx). 2.
    pub max_retries: u32,
    /// Wait before the first retry (s); it doubles for each later one. 2: an overloaded API
    /// recovers in seconds.
    pub retry_backoff_s: f64,
    /// Images kept in the conversation, newest first; older ones are replaced by a line of text.
    /// 4: the current view and the few before it (each costs the model ~1-2k tokens of context).
    pub keep_images: usize,
}

impl Default for LlmParams {
    fn default() -> Self {
        Self {
            dialect: Dialect::Anthropic,
            base_url: "https://api.anthropic.com".into(),
            model: "claude-sonnet-4-5".into(),
            api_key_env: Some("ANTHROPIC_API_KEY".into()),
            api_key: None,
            max_turns: 40,
            max_tokens: 4096,
            temperature: 0.0,
            timeout_s: 120.0,
            max_retries: 2,
            retry_backoff_s: 2.0,
            keep_images: 4,
        }
    }
}

impl LlmParams {
    /// The key to send: [`LlmParams::api_key`] when set, else the value of the variable
    /// `api_key_env` names, looked up through `lookup`; `None` when no variable is named. An
    /// error (naming the variable, never a value) when the variable is unset or empty.
    pub fn resolve_api_key(
        &self,
        lookup: impl Fn(&str) -> Option<String>,
    ) -> Result<Option<ApiKey>, String> {
        match (&self.api_key, &self.api_key_env) {
            (Some(key), _) => Ok(Some(key.clone())),
            (None, None) => Ok(None),
            (None, Some(var)) => lookup(var)
                .as_deref()
                .and_then(ApiKey::new)
                .map(Some)
                .ok_or_else(|| {
                    format!(
                        "the environment variable {var} that should hold the LLM API key is unset or empty"
                    )
                }),
        }
    }

    fn wire_dialect(&self) -> VlmDialect {
        match self.dialect {
            Dialect::Openai => VlmDialect::OpenAiChat,
            Dialect::Anthropic => VlmDialect::AnthropicMessages,
        }
    }
}

/// The system prompt: the server's instructions, then the task.
pub fn system_prompt(instructions: &str) -> String {
    let task = "Your task: answer the challenge question the user gives, using only these tools. \
If the question asks you to find an object (object reference), end by calling publish with that one object handle. \
If it asks how many (numerical), end by calling publish with the handles of every matching object and mode count. \
Otherwise it is an instruction to follow: drive_to each place in the order it gives, keeping out of anything it says to avoid; \
the path driven is the answer, and you reply with a short sentence, without a tool call, when you are done. \
Every call costs platform time out of the question's budget: do not waste calls.";
    if instructions.trim().is_empty() {
        task.to_string()
    } else {
        format!("{}\n\n{task}", instructions.trim())
    }
}

/// The tools `allows` lets through, as the dialect's tool definitions: Anthropic
/// `{name, description, input_schema}`, OpenAI `{type: "function", function: {name,
/// description, parameters}}`.
pub fn tool_definitions(
    dialect: VlmDialect,
    tools: &[Tool],
    allows: impl Fn(&str) -> bool,
) -> Vec<Value> {
    tools
        .iter()
        .filter(|t| allows(&t.name))
        .map(|t| {
            let mut schema = (*t.input_schema).clone();
            schema.remove("$schema");
            let schema = Value::Object(schema);
            let description = t.description.as_deref().unwrap_or_default();
            match dialect {
                VlmDialect::AnthropicMessages => json!({
                    "name": t.name,
                    "description": description,
                    "input_schema": schema,
                }),
                VlmDialect::OpenAiChat => json!({
                    "type": "function",
                    "function": {"name": t.name, "description": description, "parameters": schema},
                }),
            }
        })
        .collect()
}

/// The name of a tool definition of either dialect.
fn definition_name(def: &Value) -> Option<&str> {
    def.get("name")
        .or_else(|| def.get("function").and_then(|f| f.get("name")))
        .and_then(Value::as_str)
}

/// Run the agent on `question` until it ends, the budget does, or it gives up.
pub async fn run(session: &mut AgentSession, question: &str, params: &LlmParams) -> AgentOutcome {
    let mut answer = Answer::default();
    let ending = converse(session, question, params, &mut answer).await;
    if let Ending::GaveUp { reason } = &ending {
        tracing::warn!(model = %params.model, "LLM agent gave up: {reason}");
    }
    AgentOutcome {
        answer,
        ending,
        plan: None,
    }
}

async fn converse(
    session: &mut AgentSession,
    question: &str,
    params: &LlmParams,
    answer: &mut Answer,
) -> Ending {
    let gave_up = |reason: String| Ending::GaveUp { reason };
    let key = match params.resolve_api_key(crate::config::env_string) {
        Ok(key) => key,
        Err(e) => return gave_up(e),
    };
    let wire = match Wire::new(params, key) {
        Ok(w) => w,
        Err(e) => return gave_up(e),
    };
    let tools = match session.server.client.list_all_tools().await {
        Ok(t) => t,
        Err(e) => return gave_up(format!("the server's tools could not be listed: {e}")),
    };
    let definitions = tool_definitions(wire.dialect, &tools, |t| session.allows(t));
    let publish_only: Vec<Value> = definitions
        .iter()
        .filter(|d| definition_name(d) == Some("publish"))
        .cloned()
        .collect();
    let instructions = session
        .server
        .client
        .peer_info()
        .and_then(|info| info.instructions.clone())
        .unwrap_or_default();
    let mut convo = Conversation::new(wire.dialect, system_prompt(&instructions), definitions);
    convo.push_user_text(question);

    let mut budget_spent = false;
    for turn in 1..=params.max_turns {
        // The turn after the budget went is the model's last: only publish is offered.
        let last_chance = budget_spent;
        convo.prune_images(params.keep_images);
        let body = convo.body(params, last_chance.then_some(publish_only.as_slice()));
        let reply = match wire.send(&body).await {
            Ok(r) => r,
            Err(e) => return gave_up(e),
        };
        let reply = match parse_reply(wire.dialect, &reply) {
            Ok(r) => r,
            Err(e) => {
                return gave_up(format!(
                    "the model's answer could not be read ({}): {}",
                    wire.dialect.name(),
                    wire.redact(&e)
                ));
            }
        };
        tracing::debug!(
            turn,
            calls = reply.calls.len(),
            stop = reply.stop_reason.as_deref().unwrap_or(""),
            "LLM turn"
        );
        convo.push_assistant(reply.message);
        if reply.calls.is_empty() {
            return if budget_spent {
                Ending::Budget
            } else {
                Ending::Agent
            };
        }
        let mut outputs = Vec::with_capacity(reply.calls.len());
        for call in reply.calls {
            if budget_spent && call.name != "publish" {
                outputs.push(ToolOutput::note(
                    call.id,
                    "Not sent: the question's budget is spent; only publish is served.",
                ));
                continue;
            }
            let arguments = match call.arguments {
                Ok(a) => a,
                Err(e) => {
                    outputs.push(ToolOutput::note(
                        call.id,
                        &format!("Not sent: the arguments are not a JSON object ({e})."),
                    ));
                    continue;
                }
            };
            let result = match session.call(&call.name, arguments).await {
                Ok(r) => r,
                Err(e) => return gave_up(format!("the {} call failed: {e:#}", call.name)),
            };
            let refused = result.is_error == Some(true);
            if !refused && call.name == "publish" {
                *answer = published_answer(&result);
                return if budget_spent {
                    Ending::Budget
                } else {
                    Ending::Agent
                };
            }
            if refused && refusal_code(&result) == BUDGET_CODE {
                budget_spent = true;
            }
            outputs.push(ToolOutput::from_result(call.id, &result));
        }
        if last_chance {
            return Ending::Budget;
        }
        convo.push_results(outputs);
    }
    if budget_spent {
        Ending::Budget
    } else {
        gave_up(format!(
            "the model did not finish within max_turns = {} requests",
            params.max_turns
        ))
    }
}

/// The answer a `publish` result carries: its `box` and `count`.
pub fn published_answer(result: &CallToolResult) -> Answer {
    #[derive(Deserialize)]
    struct Published {
        #[serde(rename = "box")]
        bbox: Option<AnswerBox>,
        count: Option<i64>,
    }
    let published = result
        .structured_content
        .clone()
        .and_then(|v| serde_json::from_value::<Published>(v).ok());
    match published {
        Some(p) => Answer {
            marker: p.bbox,
            count: p.count,
        },
        None => Answer::default(),
    }
}

/// The HTTP side: endpoint, headers (the key among them, marked sensitive) and the client.
struct Wire {
    http: reqwest::Client,
    dialect: VlmDialect,
    endpoint: Url,
    headers: HeaderMap,
    key: Option<ApiKey>,
    timeout: Duration,
    max_retries: u32,
    backoff: Duration,
}

impl Wire {
    fn new(params: &LlmParams, key: Option<ApiKey>) -> Result<Wire, String> {
        if params.timeout_s.is_nan() || params.timeout_s <= 0.0 {
            return Err("the LLM timeout_s must be longer than zero".into());
        }
        let dialect = params.wire_dialect();
        let mut config = VlmConfig::new(dialect, params.base_url.clone(), params.model.clone());
        config.api_key_env = params.api_key_env.clone();
        let endpoint = config
            .endpoint()
            .map_err(|e| format!("LLM endpoint: {e}"))?;
        let headers =
            dialect_headers(&config, key.as_ref()).map_err(|e| format!("LLM API key: {e}"))?;
        let mut builder = reqwest::Client::builder()
            .user_agent(concat!("embodied-nav-mcp/", env!("CARGO_PKG_VERSION")));
        if is_loopback(&endpoint) {
            builder = builder.no_proxy();
        }
        let http = builder
            .build()
            .map_err(|e| format!("the HTTP client could not be built: {e}"))?;
        Ok(Wire {
            http,
            dialect,
            endpoint,
            headers,
            key,
            timeout: Duration::from_secs_f64(params.timeout_s),
            max_retries: params.max_retries,
            backoff: Duration::from_secs_f64(params.retry_backoff_s.max(0.0)),
        })
    }

    fn redact(&self, text: &str) -> String {
        match &self.key {
            Some(key) => key.redact(text),
            None => text.to_string(),
        }
    }

    /// POST `body`, retrying what may pass; the answer as JSON, or a readable reason.
    async fn send(&self, body: &Value) -> Result<Value, String> {
        let body = body.to_string();
        let mut attempts = 0u32;
        let text = loop {
            attempts += 1;
            match post_json(
                &self.http,
                &self.endpoint,
                &self.headers,
                self.timeout,
                body.clone(),
            )
            .await
            {
                Ok(text) => break text,
                Err(failure) if failure.retryable() && attempts <= self.max_retries => {
                    let wait = self.backoff.saturating_mul(1u32 << (attempts - 1).min(16));
                    tracing::warn!(
                        attempt = attempts,
                        failure = %self.redact(&failure.summary()),
                        "LLM request failed; retrying"
                    );
                    tokio::time::sleep(wait).await;
                }
                Err(failure) => return Err(self.reason(failure, attempts)),
            }
        };
        serde_json::from_str(&text).map_err(|e| {
            format!(
                "the model's API ({}) answered with something other than JSON ({e}); it began: {}",
                self.endpoint,
                excerpt(&self.redact(&text), EXCERPT_CHARS)
            )
        })
    }

    fn reason(&self, failure: Failure, attempts: u32) -> String {
        let tries = if attempts == 1 {
            "1 attempt".to_string()
        } else {
            format!("{attempts} attempts")
        };
        let at = format!("the model's API at {}", self.endpoint);
        let why = match failure {
            Failure::Timeout => format!("{at} did not answer within {:?}", self.timeout),
            Failure::Connect(d) => format!("{at} could not be reached: {d}"),
            Failure::Transport(d) => format!("the connection to {at} broke: {d}"),
            Failure::Status { status, body } => format!(
                "{at} answered HTTP {status}: {}",
                excerpt(&self.redact(&body), EXCERPT_CHARS)
            ),
        };
        self.redact(&format!("{why} ({tries})"))
    }
}

/// One tool call the model asked for.
#[derive(Debug, Clone, PartialEq)]
struct ToolCall {
    id: String,
    name: String,
    /// The arguments, or why they are not a JSON object.
    arguments: Result<Value, String>,
}

/// One model answer.
#[derive(Debug, Clone, PartialEq)]
struct Reply {
    /// The assistant message to keep in the conversation.
    message: Value,
    calls: Vec<ToolCall>,
    stop_reason: Option<String>,
}

/// The arguments of a call, as a JSON object (a string of JSON for OpenAI).
fn call_arguments(raw: Option<&Value>) -> Result<Value, String> {
    let value = match raw {
        None | Some(Value::Null) => return Ok(Value::Object(Map::new())),
        Some(Value::String(s)) if s.trim().is_empty() => return Ok(Value::Object(Map::new())),
        Some(Value::String(s)) => serde_json::from_str(s).map_err(|e| e.to_string())?,
        Some(v) => v.clone(),
    };
    if value.is_object() {
        Ok(value)
    } else {
        Err(format!("{value} is not an object"))
    }
}

fn parse_reply(dialect: VlmDialect, body: &Value) -> Result<Reply, String> {
    let text_of = |v: Option<&Value>| v.and_then(Value::as_str).map(str::to_string);
    match dialect {
        VlmDialect::AnthropicMessages => {
            let content = body
                .get("content")
                .and_then(Value::as_array)
                .ok_or("no content array (not a messages response)")?;
            let mut calls = Vec::new();
            for block in content {
                if block.get("type").and_then(Value::as_str) == Some("tool_use") {
                    calls.push(ToolCall {
                        id: text_of(block.get("id")).ok_or("a tool_use block without an id")?,
                        name: text_of(block.get("name"))
                            .ok_or("a tool_use block without a name")?,
                        arguments: call_arguments(block.get("input")),
                    });
                }
            }
            Ok(Reply {
                message: json!({"role": "assistant", "content": content}),
                calls,
                stop_reason: text_of(body.get("stop_reason")),
            })
        }
        VlmDialect::OpenAiChat => {
            let choice = body
                .get("choices")
                .and_then(Value::as_array)
                .and_then(|c| c.first())
                .ok_or("no choices (not a chat completion)")?;
            let message = choice.get("message").ok_or("a choice without a message")?;
            let tool_calls: Vec<Value> = message
                .get("tool_calls")
                .and_then(Value::as_array)
                .cloned()
                .unwrap_or_default();
            let mut calls = Vec::new();
            for c in &tool_calls {
                let function = c.get("function").ok_or("a tool call without a function")?;
                calls.push(ToolCall {
                    id: text_of(c.get("id")).ok_or("a tool call without an id")?,
                    name: text_of(function.get("name")).ok_or("a tool call without a name")?,
                    arguments: call_arguments(function.get("arguments")),
                });
            }
            let mut kept = json!({
                "role": "assistant",
                "content": message.get("content").cloned().unwrap_or(Value::Null),
            });
            if !tool_calls.is_empty() {
                kept["tool_calls"] = Value::Array(tool_calls);
            }
            Ok(Reply {
                message: kept,
                calls,
                stop_reason: text_of(choice.get("finish_reason")),
            })
        }
    }
}

/// A tool's answer, as it goes back to the model.
#[derive(Debug, Clone, PartialEq)]
struct ToolOutput {
    id: String,
    text: String,
    /// (media type, base64 data)
    images: Vec<(String, String)>,
    is_error: bool,
}

impl ToolOutput {
    fn from_result(id: String, r: &CallToolResult) -> ToolOutput {
        let mut text = result_text(r);
        if text.trim().is_empty() {
            text = r
                .structured_content
                .as_ref()
                .map(Value::to_string)
                .unwrap_or_else(|| "(no content)".into());
        }
        let images = r
            .content
            .iter()
            .filter_map(|c| match c {
                ContentBlock::Image(i) => Some((i.mime_type.clone(), i.data.clone())),
                _ => None,
            })
            .collect();
        ToolOutput {
            id,
            text,
            images,
            is_error: r.is_error == Some(true),
        }
    }

    /// A result the agent itself gives (nothing was sent to the server).
    fn note(id: String, text: &str) -> ToolOutput {
        ToolOutput {
            id,
            text: text.to_string(),
            images: Vec::new(),
            is_error: true,
        }
    }
}

/// The conversation so far, in the dialect's shapes.
struct Conversation {
    dialect: VlmDialect,
    system: String,
    tools: Vec<Value>,
    messages: Vec<Value>,
}

/// What stands in for an image dropped from the conversation.
const IMAGE_DROPPED: &str = "[an older image, dropped from the conversation]";

impl Conversation {
    fn new(dialect: VlmDialect, system: String, tools: Vec<Value>) -> Self {
        Self {
            dialect,
            system,
            tools,
            messages: Vec::new(),
        }
    }

    fn push_user_text(&mut self, text: &str) {
        self.messages.push(json!({"role": "user", "content": text}));
    }

    fn push_assistant(&mut self, message: Value) {
        self.messages.push(message);
    }

    /// The results of one turn's calls: Anthropic, one user message of `tool_result` blocks
    /// (images inside, base64); OpenAI, one `tool` message each, then one user message with the
    /// images as data URLs.
    fn push_results(&mut self, outputs: Vec<ToolOutput>) {
        match self.dialect {
            VlmDialect::AnthropicMessages => {
                let blocks: Vec<Value> = outputs
                    .into_iter()
                    .map(|o| {
                        let mut content = vec![json!({"type": "text", "text": o.text})];
                        content.extend(o.images.into_iter().map(|(media_type, data)| {
                            json!({"type": "image", "source": {"type": "base64", "media_type": media_type, "data": data}})
                        }));
                        json!({
                            "type": "tool_result",
                            "tool_use_id": o.id,
                            "content": content,
                            "is_error": o.is_error,
                        })
                    })
                    .collect();
                self.messages
                    .push(json!({"role": "user", "content": blocks}));
            }
            VlmDialect::OpenAiChat => {
                let mut images = Vec::new();
                for o in outputs {
                    self.messages.push(
                        json!({"role": "tool", "tool_call_id": o.id.clone(), "content": o.text}),
                    );
                    for (media_type, data) in o.images {
                        images.push(json!({"type": "text", "text": format!("Image from the result of tool call {}:", o.id)}));
                        images.push(json!({"type": "image_url", "image_url": {"url": format!("data:{media_type};base64,{data}")}}));
                    }
                }
                if !images.is_empty() {
                    self.messages
                        .push(json!({"role": "user", "content": images}));
                }
            }
        }
    }

    /// Keep the newest `keep` images; replace older ones by a line of text.
    fn prune_images(&mut self, keep: usize) {
        let mut seen = 0usize;
        for message in self.messages.iter_mut().rev() {
            prune_in(message, keep, &mut seen);
        }
    }

    /// The request body; `tools` overrides the definitions (the last turn offers publish only).
    fn body(&self, params: &LlmParams, tools: Option<&[Value]>) -> Value {
        let tools = tools.unwrap_or(&self.tools);
        let mut body = match self.dialect {
            VlmDialect::AnthropicMessages => json!({
                "model": params.model,
                "max_tokens": params.max_tokens,
                "temperature": params.temperature,
                "system": self.system,
                "messages": self.messages,
            }),
            VlmDialect::OpenAiChat => {
                let mut messages = vec![json!({"role": "system", "content": self.system})];
                messages.extend(self.messages.iter().cloned());
                json!({
                    "model": params.model,
                    "max_tokens": params.max_tokens,
                    "temperature": params.temperature,
                    "messages": messages,
                })
            }
        };
        if !tools.is_empty() {
            body["tools"] = Value::Array(tools.to_vec());
        }
        body
    }
}

/// Whether `v` is an image block of either dialect.
fn is_image(v: &Value) -> bool {
    matches!(
        v.get("type").and_then(Value::as_str),
        Some("image" | "image_url")
    )
}

/// Walk `v` newest-last (arrays in reverse), counting images; past `keep`, replace them.
fn prune_in(v: &mut Value, keep: usize, seen: &mut usize) {
    if is_image(v) {
        *seen += 1;
        if *seen > keep {
            *v = json!({"type": "text", "text": IMAGE_DROPPED});
        }
        return;
    }
    match v {
        Value::Array(items) => {
            for item in items.iter_mut().rev() {
                prune_in(item, keep, seen);
            }
        }
        Value::Object(map) => {
            if let Some(content) = map.get_mut("content") {
                prune_in(content, keep, seen);
            }
        }
        _ => {}
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tool(name: &str) -> Tool {
        let mut schema = Map::new();
        schema.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        schema.insert("type".into(), json!("object"));
        schema.insert("properties".into(), json!({"phrase": {"type": "string"}}));
        Tool::new(name.to_string(), format!("{name} does things"), schema)
    }

    #[test]
    fn definitions_take_each_dialects_shape_and_drop_forbidden_tools() {
        let tools = [tool("ground"), tool("explore"), tool("publish")];
        let a = tool_definitions(VlmDialect::AnthropicMessages, &tools, |t| t != "explore");
        assert_eq!(a.len(), 2);
        assert_eq!(
            a[0],
            json!({"name": "ground", "description": "ground does things",
                   "input_schema": {"type": "object", "properties": {"phrase": {"type": "string"}}}})
        );
        let o = tool_definitions(VlmDialect::OpenAiChat, &tools, |_| true);
        assert_eq!(o.len(), 3);
        assert_eq!(o[2]["type"], "function");
        assert_eq!(o[2]["function"]["name"], "publish");
        assert_eq!(o[2]["function"]["parameters"]["type"], "object");
        assert!(o[2]["function"]["parameters"].get("$schema").is_none());
        assert_eq!(definition_name(&o[1]), Some("explore"));
        assert_eq!(definition_name(&a[1]), Some("publish"));
    }

    #[test]
    fn replies_are_read_per_dialect() {
        let a = json!({"content": [
            {"type": "text", "text": "Looking."},
            {"type": "tool_use", "id": "tu_1", "name": "ground", "input": {"phrase": "chair"}},
            {"type": "tool_use", "id": "tu_2", "name": "publish", "input": ["obj_1"]}
        ], "stop_reason": "tool_use"});
        let r = parse_reply(VlmDialect::AnthropicMessages, &a).unwrap();
        assert_eq!(r.calls.len(), 2);
        assert_eq!(r.calls[0].id, "tu_1");
        assert_eq!(r.calls[0].arguments, Ok(json!({"phrase": "chair"})));
        assert!(r.calls[1].arguments.is_err());
        assert_eq!(r.message["role"], "assistant");
        assert_eq!(r.message["content"].as_array().map(Vec::len), Some(3));
        assert_eq!(r.stop_reason.as_deref(), Some("tool_use"));

        let o = json!({"choices": [{"message": {"role": "assistant", "content": null, "refusal": null,
            "tool_calls": [{"id": "call_9", "type": "function",
                            "function": {"name": "nearest", "arguments": "{\"candidates\":[\"obj_1\"],\"anchor\":\"obj_2\"}"}},
                           {"id": "call_10", "type": "function", "function": {"name": "explore", "arguments": ""}}]},
            "finish_reason": "tool_calls"}]});
        let r = parse_reply(VlmDialect::OpenAiChat, &o).unwrap();
        assert_eq!(r.calls.len(), 2);
        assert_eq!(
            r.calls[0].arguments,
            Ok(json!({"candidates": ["obj_1"], "anchor": "obj_2"}))
        );
        assert_eq!(r.calls[1].arguments, Ok(json!({})));
        // Only role, content and tool_calls go back.
        assert!(r.message.get("refusal").is_none());
        assert_eq!(r.message["tool_calls"].as_array().map(Vec::len), Some(2));

        let plain = json!({"choices": [{"message": {"role": "assistant", "content": "Done."}, "finish_reason": "stop"}]});
        let r = parse_reply(VlmDialect::OpenAiChat, &plain).unwrap();
        assert!(r.calls.is_empty());
        assert!(r.message.get("tool_calls").is_none());

        assert!(parse_reply(VlmDialect::OpenAiChat, &a).is_err());
        assert!(parse_reply(VlmDialect::AnthropicMessages, &o).is_err());
    }

    fn output(id: &str, images: usize) -> ToolOutput {
        ToolOutput {
            id: id.into(),
            text: format!("{{\"id\":\"{id}\"}}"),
            images: (0..images)
                .map(|i| ("image/jpeg".to_string(), format!("DATA{id}{i}")))
                .collect(),
            is_error: false,
        }
    }

    #[test]
    fn results_carry_text_and_images_per_dialect() {
        let mut a = Conversation::new(VlmDialect::AnthropicMessages, "sys".into(), vec![]);
        a.push_results(vec![output("tu_1", 1), output("tu_2", 0)]);
        assert_eq!(a.messages.len(), 1);
        let blocks = &a.messages[0]["content"];
        assert_eq!(blocks[0]["type"], "tool_result");
        assert_eq!(blocks[0]["tool_use_id"], "tu_1");
        assert_eq!(blocks[0]["content"][0]["text"], "{\"id\":\"tu_1\"}");
        assert_eq!(
            blocks[0]["content"][1],
            json!({"type": "image", "source": {"type": "base64", "media_type": "image/jpeg", "data": "DATAtu_10"}})
        );
        assert_eq!(blocks[1]["content"].as_array().map(Vec::len), Some(1));

        let mut o = Conversation::new(VlmDialect::OpenAiChat, "sys".into(), vec![]);
        o.push_results(vec![output("c1", 1), output("c2", 0)]);
        assert_eq!(o.messages.len(), 3);
        assert_eq!(o.messages[0]["role"], "tool");
        assert_eq!(o.messages[0]["tool_call_id"], "c1");
        assert_eq!(o.messages[1]["tool_call_id"], "c2");
        assert_eq!(o.messages[2]["role"], "user");
        assert_eq!(
            o.messages[2]["content"][1]["image_url"]["url"],
            "data:image/jpeg;base64,DATAc10"
        );
        // No images, no user message.
        o.push_results(vec![output("c3", 0)]);
        assert_eq!(o.messages.len(), 4);
    }

    #[test]
    fn older_images_are_dropped_newest_kept() {
        let mut a = Conversation::new(VlmDialect::AnthropicMessages, "sys".into(), vec![]);
        a.push_user_text("q");
        a.push_results(vec![output("t1", 2)]);
        a.push_results(vec![output("t2", 1)]);
        a.prune_images(2);
        let first = &a.messages[1]["content"][0]["content"];
        assert_eq!(first[1], json!({"type": "text", "text": IMAGE_DROPPED}));
        assert_eq!(first[2]["type"], "image");
        assert_eq!(a.messages[2]["content"][0]["content"][1]["type"], "image");
        assert_eq!(a.messages[0]["content"], "q");

        let mut o = Conversation::new(VlmDialect::OpenAiChat, "sys".into(), vec![]);
        o.push_results(vec![output("c1", 1)]);
        o.push_results(vec![output("c2", 1)]);
        o.prune_images(1);
        assert_eq!(o.messages[1]["content"][1]["text"], IMAGE_DROPPED);
        assert_eq!(o.messages[3]["content"][1]["type"], "image_url");
    }

    #[test]
    fn bodies_take_each_dialects_shape() {
        let params = LlmParams {
            model: "m".into(),
            ..LlmParams::default()
        };
        let mut a = Conversation::new(
            VlmDialect::AnthropicMessages,
            "sys".into(),
            vec![json!({"name": "ground"})],
        );
        a.push_user_text("q");
        let b = a.body(&params, None);
        assert_eq!(b["system"], "sys");
        assert_eq!(b["model"], "m");
        assert_eq!(b["temperature"], 0.0);
        assert_eq!(b["max_tokens"], 4096);
        assert_eq!(b["tools"][0]["name"], "ground");
        assert_eq!(b["messages"][0], json!({"role": "user", "content": "q"}));
        assert!(a.body(&params, Some(&[])).get("tools").is_none());

        let mut o = Conversation::new(VlmDialect::OpenAiChat, "sys".into(), vec![]);
        o.push_user_text("q");
        let b = o.body(&params, None);
        assert!(b.get("system").is_none());
        assert_eq!(
            b["messages"][0],
            json!({"role": "system", "content": "sys"})
        );
        assert_eq!(b["messages"][1], json!({"role": "user", "content": "q"}));
        assert!(b.get("tools").is_none());
    }

    #[test]
    fn the_key_comes_from_the_named_variable_and_never_into_errors() {
        let p = LlmParams {
            api_key_env: Some("LLM_KEY_FOR_TEST".into()),
            ..LlmParams::default()
        };
        let key = p
            .resolve_api_key(|v| (v == "LLM_KEY_FOR_TEST").then(|| " sk-abc ".to_string()))
            .unwrap();
        assert_eq!(key, ApiKey::new("sk-abc"));
        assert_eq!(format!("{key:?}"), "Some(ApiKey(<redacted>))");
        let err = p.resolve_api_key(|_| None).unwrap_err();
        assert!(err.contains("LLM_KEY_FOR_TEST"), "{err}");
        assert!(p.resolve_api_key(|_| Some("  ".into())).is_err());
        let none = LlmParams {
            api_key_env: None,
            ..LlmParams::default()
        };
        assert_eq!(none.resolve_api_key(|_| Some("x".into())), Ok(None));
        let given = LlmParams {
            api_key: ApiKey::new("sk-given"),
            ..p
        };
        assert_eq!(given.resolve_api_key(|_| None), Ok(ApiKey::new("sk-given")));
        assert_eq!(
            ApiKey::new("sk-given").map(|k| k.redact("echo sk-given!")),
            Some("echo <redacted>!".to_string())
        );
    }

    #[test]
    fn params_read_from_toml_with_defaults() {
        let p: LlmParams = toml::from_str(
            "dialect = \"openai\"\nbase_url = \"http://127.0.0.1:8000/v1\"\nmodel = \"qwen\"\nmax_turns = 7\n",
        )
        .unwrap();
        assert_eq!(p.dialect, Dialect::Openai);
        assert_eq!(p.max_turns, 7);
        assert_eq!(p.max_tokens, 4096);
        assert_eq!(p.temperature, 0.0);
        assert_eq!(p.api_key_env.as_deref(), Some("ANTHROPIC_API_KEY"));
        assert!(toml::from_str::<LlmParams>("max_turn = 7\n").is_err());
    }

    #[test]
    fn the_system_prompt_is_the_instructions_then_the_task() {
        let s = system_prompt("Use the tools.");
        assert!(s.starts_with("Use the tools.\n\nYour task:"), "{s}");
        assert!(s.contains("publish"));
        assert!(system_prompt("").starts_with("Your task:"));
    }

    #[test]
    fn a_publish_result_gives_the_answer() {
        let mut r = CallToolResult::structured(json!({"sent": "marker", "handle": "obj_3",
            "box": {"centre": [1.0, 2.0, 0.5], "size": [0.6, 0.5, 0.9], "yaw_deg": 30.0}}));
        assert_eq!(
            published_answer(&r).marker,
            Some(AnswerBox {
                centre: [1.0, 2.0, 0.5],
                size: [0.6, 0.5, 0.9],
                yaw_deg: 30.0
            })
        );
        r.structured_content = Some(json!({"sent": "count", "count": 3, "counted": ["obj_1"]}));
        assert_eq!(
            published_answer(&r),
            Answer {
                marker: None,
                count: Some(3)
            }
        );
    }
}
