//! The server's HTTP VLM client: one [`VlmClient`] (one `reqwest::Client`, connection-pooled)
//! implementing [`Grounder`] in either of two dialects, chosen by [`VlmConfig::dialect`]:
//!
//! - [`VlmDialect::OpenAiChat`], the OpenAI-compatible chat completions API that OpenAI, vLLM,
//!   Ollama and llama.cpp servers speak: `POST {base_url}/chat/completions` (base_url like
//!   `http://127.0.0.1:8080/v1`), one user message of `[text, image_url(data URL)]`,
//!   `temperature` 0; the answer is `choices[0].message.content`.
//! - [`VlmDialect::AnthropicMessages`]: `POST {base_url}/v1/messages` with `x-api-key` and
//!   `anthropic-version: 2023-06-01`, one user message of `[image(base64), text]`; the answer is
//!   the concatenated `content[*].text` blocks.
//!
//! The prompt is exactly `contract::vlm::grounding_prompt(phrase, w, h)` and the answer is parsed
//! strictly with `contract::vlm::parse_answer` against the face's size. Timeouts, connection
//! errors, 429 and 5xx are retried up to [`VlmConfig::max_retries`] times with exponential backoff;
//! other 4xx never are. Every failure is a [`GroundError`] with a stable code.
//!
//! The API key comes in [`VlmConfig::api_key`], read by the configuration (`crate::config` reads
//! the variable `[vlm] api_key_env` names; nothing here reads the environment); it is sent as a
//! sensitive header and never appears in `Debug` output, logs or error excerpts.
//!
//! ```no_run
//! use embodied_nav_mcp::perception::vlm_client::{VlmClient, VlmConfig, VlmDialect};
//! let config = VlmConfig::new(VlmDialect::OpenAiChat, "http://127.0.0.1:8080/v1", "qwen2.5-vl");
//! config.require_png()?; // the simulator's VLM reads PNG only
//! let client = VlmClient::new(config)?;
//! # Ok::<(), embodied_nav_mcp::perception::vlm_client::VlmConfigError>(())
//! ```

use std::fmt;
use std::net::IpAddr;
use std::time::{Duration, Instant};

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use reqwest::Url;
use reqwest::header::{AUTHORIZATION, CONTENT_TYPE, HeaderMap, HeaderName, HeaderValue};
use serde::Deserialize;
use serde_json::json;

use crate::contract::vlm::{VlmBox, grounding_prompt, parse_answer};

use super::faces::{EncodedFace, Face, FaceError, FaceFormat};
use super::grounder::{EXCERPT_CHARS, GroundError, GroundFuture, Grounder, excerpt};

/// The `anthropic-version` header value the messages dialect is written against.
pub const ANTHROPIC_VERSION: &str = "2023-06-01";

/// Which HTTP API the VLM server speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VlmDialect {
    /// OpenAI-compatible chat completions (OpenAI, vLLM, Ollama, llama.cpp server).
    OpenAiChat,
    /// Anthropic messages.
    AnthropicMessages,
}

impl VlmDialect {
    /// Stable name, used in logs and errors.
    pub fn name(&self) -> &'static str {
        match self {
            VlmDialect::OpenAiChat => "openai_chat",
            VlmDialect::AnthropicMessages => "anthropic_messages",
        }
    }
}

/// How to reach the VLM. The key is an [`ApiKey`], whose `Debug` is redacted, so deriving `Debug`
/// is safe.
#[derive(Debug, Clone, PartialEq)]
pub struct VlmConfig {
    pub dialect: VlmDialect,
    /// Server root: `http://127.0.0.1:8080/v1` for OpenAI-compatible servers (the path
    /// `/chat/completions` is appended), `https://api.anthropic.com` for Anthropic (`/v1/messages`).
    pub base_url: String,
    pub model: String,
    /// Name of the environment variable holding the API key (for messages: the configuration
    /// reads it); `None`: send no key (local servers).
    pub api_key_env: Option<String>,
    /// The key itself; required when `api_key_env` names a variable.
    pub api_key: Option<ApiKey>,
    /// Limit on one HTTP attempt, connection to last body byte. 60 s: a large VLM on one GPU
    /// answers a 640x640 face in seconds; a minute means it is stuck or queued.
    pub timeout: Duration,
    /// Retries after the first attempt, for timeouts, connection errors, 429 and 5xx only. 2.
    pub max_retries: u32,
    /// Wait before the first retry; it doubles for each later one. 500 ms.
    pub initial_backoff: Duration,
    /// How faces are encoded. PNG by default (lossless; required by the simulator's VLM).
    pub image_format: FaceFormat,
    /// Limit on the answer's length in tokens. 1024: a dozen boxes of JSON fit in a few hundred.
    pub max_tokens: u32,
}

impl VlmConfig {
    /// A configuration with the default timeout, retries, backoff, PNG faces and max_tokens.
    pub fn new(dialect: VlmDialect, base_url: impl Into<String>, model: impl Into<String>) -> Self {
        Self {
            dialect,
            base_url: base_url.into(),
            model: model.into(),
            api_key_env: None,
            api_key: None,
            timeout: Duration::from_secs(60),
            max_retries: 2,
            initial_backoff: Duration::from_millis(500),
            image_format: FaceFormat::Png,
            max_tokens: 1024,
        }
    }

    /// Refuse any format but PNG: the simulator's VLM reads palette colours back exactly, which
    /// JPEG's lossy compression breaks. `serve --sim` calls this.
    pub fn require_png(&self) -> Result<(), VlmConfigError> {
        match self.image_format {
            FaceFormat::Png => Ok(()),
            other => Err(VlmConfigError::PngRequired { format: other }),
        }
    }

    /// The URL the dialect posts to.
    pub fn endpoint(&self) -> Result<Url, VlmConfigError> {
        let base = self.base_url.trim_end_matches('/');
        let path = match self.dialect {
            VlmDialect::OpenAiChat => "/chat/completions",
            VlmDialect::AnthropicMessages => "/v1/messages",
        };
        let bad = |detail: String| VlmConfigError::BadBaseUrl {
            url: self.base_url.clone(),
            detail,
        };
        let url = Url::parse(&format!("{base}{path}")).map_err(|e| bad(e.to_string()))?;
        if !matches!(url.scheme(), "http" | "https") {
            return Err(bad(format!("scheme {} is not http or https", url.scheme())));
        }
        if url.host_str().is_none() {
            return Err(bad("no host".into()));
        }
        Ok(url)
    }
}

/// Why a [`VlmClient`] could not be made.
#[derive(Debug, thiserror::Error)]
pub enum VlmConfigError {
    #[error(
        "the simulator's VLM reads PNG only: set the VLM image_format to PNG (it is {format:?})"
    )]
    PngRequired { format: FaceFormat },
    #[error("the VLM base_url {url:?} is not usable: {detail}")]
    BadBaseUrl { url: String, detail: String },
    #[error("the environment variable {var} that should hold the VLM API key is unset or empty")]
    MissingApiKey { var: String },
    #[error("the VLM API key in {var} has characters an HTTP header cannot carry")]
    BadApiKey { var: String },
    #[error("the VLM timeout must be longer than zero")]
    ZeroTimeout,
    #[error("the HTTP client could not be built: {0}")]
    Client(String),
}

/// An API key, kept out of every `Debug` and `Display`.
#[derive(Clone, PartialEq)]
pub struct ApiKey(String);

impl ApiKey {
    /// The key, trimmed; `None` when nothing is left.
    pub fn new(key: &str) -> Option<ApiKey> {
        let key = key.trim();
        (!key.is_empty()).then(|| ApiKey(key.to_string()))
    }

    /// `text` with the key (should a server echo it) replaced by `<redacted>`.
    pub fn redact(&self, text: &str) -> String {
        text.replace(self.0.as_str(), "<redacted>")
    }
}

impl fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("ApiKey(<redacted>)")
    }
}

/// The HTTP grounder.
pub struct VlmClient {
    http: reqwest::Client,
    config: VlmConfig,
    endpoint: Url,
    /// Dialect and auth headers, the key marked sensitive.
    headers: HeaderMap,
    api_key: Option<ApiKey>,
}

impl fmt::Debug for VlmClient {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("VlmClient")
            .field("config", &self.config)
            .field("endpoint", &self.endpoint.as_str())
            .field("api_key", &self.api_key)
            .finish_non_exhaustive()
    }
}

impl VlmClient {
    /// A client with the key in `config` (an error when `api_key_env` names a variable and no key
    /// came with it).
    pub fn new(config: VlmConfig) -> Result<Self, VlmConfigError> {
        if config.timeout.is_zero() {
            return Err(VlmConfigError::ZeroTimeout);
        }
        let endpoint = config.endpoint()?;
        let api_key = match (&config.api_key_env, &config.api_key) {
            (None, _) => None,
            (Some(_), Some(key)) => Some(key.clone()),
            (Some(var), None) => return Err(VlmConfigError::MissingApiKey { var: var.clone() }),
        };
        let headers = dialect_headers(&config, api_key.as_ref())?;
        let mut builder = reqwest::Client::builder()
            .user_agent(concat!("embodied-nav-mcp/", env!("CARGO_PKG_VERSION")));
        // A loopback VLM (the simulator's, a local vLLM) must never be sent through a system proxy.
        if is_loopback(&endpoint) {
            builder = builder.no_proxy();
        }
        let http = builder
            .build()
            .map_err(|e| VlmConfigError::Client(e.to_string()))?;
        Ok(Self {
            http,
            config,
            endpoint,
            headers,
            api_key,
        })
    }

    /// A client whose key is looked up through `lookup` (variable name -> value) under the name
    /// `api_key_env` gives: the tests' stand-in for the configuration's environment read.
    pub fn with_env(
        mut config: VlmConfig,
        lookup: impl Fn(&str) -> Option<String>,
    ) -> Result<Self, VlmConfigError> {
        if let Some(var) = &config.api_key_env {
            config.api_key = lookup(var).as_deref().and_then(ApiKey::new);
        }
        Self::new(config)
    }

    pub fn config(&self) -> &VlmConfig {
        &self.config
    }

    /// The URL requests go to.
    pub fn endpoint(&self) -> &Url {
        &self.endpoint
    }

    /// Encode a face in the configured format.
    pub fn encode(&self, face: &Face) -> Result<EncodedFace, FaceError> {
        face.encode(self.config.image_format)
    }

    /// The request body for one face (the same bytes on every attempt).
    fn request_body(&self, phrase: &str, face: &EncodedFace) -> String {
        let prompt = grounding_prompt(phrase, face.width(), face.height());
        let media_type = face.format.media_type();
        let data = BASE64.encode(&face.bytes);
        let body = match self.config.dialect {
            VlmDialect::OpenAiChat => json!({
                "model": self.config.model,
                "messages": [{
                    "role": "user",
                    "content": [
                        {"type": "text", "text": prompt},
                        {"type": "image_url", "image_url": {"url": format!("data:{media_type};base64,{data}")}},
                    ],
                }],
                "temperature": 0,
                "max_tokens": self.config.max_tokens,
            }),
            VlmDialect::AnthropicMessages => json!({
                "model": self.config.model,
                "max_tokens": self.config.max_tokens,
                "temperature": 0,
                "messages": [{
                    "role": "user",
                    "content": [
                        {"type": "image", "source": {"type": "base64", "media_type": media_type, "data": data}},
                        {"type": "text", "text": prompt},
                    ],
                }],
            }),
        };
        body.to_string()
    }

    /// Ground `phrase` in `face`: the [`Grounder`] method as a plain async fn.
    pub async fn ground_face(
        &self,
        phrase: &str,
        face: &EncodedFace,
    ) -> Result<Vec<VlmBox>, GroundError> {
        let body = self.request_body(phrase, face);
        let mut attempts = 0u32;
        let reply = loop {
            attempts += 1;
            let started = Instant::now();
            tracing::debug!(
                dialect = self.config.dialect.name(),
                url = %self.endpoint,
                model = %self.config.model,
                phrase,
                face = face.index,
                attempt = attempts,
                "VLM request"
            );
            let outcome = self.attempt(body.clone()).await;
            let elapsed_ms = started.elapsed().as_millis() as u64;
            match outcome {
                Ok(reply) => {
                    tracing::debug!(attempt = attempts, elapsed_ms, "VLM answered");
                    break reply;
                }
                Err(failure) if failure.retryable() && attempts <= self.config.max_retries => {
                    let backoff = self
                        .config
                        .initial_backoff
                        .saturating_mul(1u32 << (attempts - 1).min(16));
                    tracing::warn!(
                        attempt = attempts,
                        elapsed_ms,
                        backoff_ms = backoff.as_millis() as u64,
                        failure = %failure.summary(),
                        "VLM attempt failed; retrying"
                    );
                    tokio::time::sleep(backoff).await;
                }
                Err(failure) => {
                    let error = self.ground_error(failure, attempts, face);
                    tracing::warn!(
                        code = error.code(),
                        attempts,
                        "VLM grounding failed: {error}"
                    );
                    return Err(error);
                }
            }
        };
        let (text, cut_short) = match self.config.dialect {
            VlmDialect::OpenAiChat => openai_answer(&reply),
            VlmDialect::AnthropicMessages => anthropic_answer(&reply),
        }
        .map_err(|detail| GroundError::BadResponse {
            dialect: self.config.dialect.name().to_string(),
            detail: format!("{detail}; body began: {}", self.redacted_excerpt(&reply)),
        })?;
        let answer = parse_answer(&text, face.width(), face.height()).map_err(|e| {
            let mut error = GroundError::from_format(e, &self.redact(&text));
            if let (true, GroundError::Malformed { detail, .. }) = (cut_short, &mut error) {
                detail.push_str(&format!(
                    " (the answer was cut off at max_tokens = {})",
                    self.config.max_tokens
                ));
            }
            error
        })?;
        tracing::debug!(boxes = answer.boxes.len(), "VLM boxes parsed");
        Ok(answer.boxes)
    }

    /// One HTTP exchange: the 2xx body, or why not.
    async fn attempt(&self, body: String) -> Result<String, Failure> {
        post_json(
            &self.http,
            &self.endpoint,
            &self.headers,
            self.config.timeout,
            body,
        )
        .await
    }

    fn ground_error(&self, failure: Failure, attempts: u32, face: &EncodedFace) -> GroundError {
        match failure {
            Failure::Timeout => GroundError::Timeout {
                timeout_ms: self.config.timeout.as_millis() as u64,
                attempts,
            },
            Failure::Connect(detail) => GroundError::Unreachable {
                url: self.endpoint.to_string(),
                detail,
                attempts,
            },
            Failure::Transport(detail) => GroundError::Transport { detail, attempts },
            Failure::Status { status, body } if status == 400 && mentions_image_format(&body) => {
                GroundError::RefusedImage {
                    status,
                    media_type: face.format.media_type().to_string(),
                    body_excerpt: self.redacted_excerpt(&body),
                }
            }
            Failure::Status { status, body } => GroundError::Http {
                status,
                body_excerpt: self.redacted_excerpt(&body),
                attempts,
            },
        }
    }

    /// `text` with the key (should a server echo it) replaced.
    fn redact(&self, text: &str) -> String {
        match &self.api_key {
            Some(key) => key.redact(text),
            None => text.to_string(),
        }
    }

    fn redacted_excerpt(&self, text: &str) -> String {
        excerpt(&self.redact(text), EXCERPT_CHARS)
    }
}

impl Grounder for VlmClient {
    fn ground<'a>(&'a self, phrase: &'a str, face: &'a EncodedFace) -> GroundFuture<'a> {
        Box::pin(self.ground_face(phrase, face))
    }

    fn face_format(&self) -> FaceFormat {
        self.config.image_format
    }
}

/// One HTTP POST of a JSON body: the 2xx body, or why not. Shared with the LLM agent
/// (`eval::agent::llm`), which speaks the same two dialects.
pub(crate) async fn post_json(
    http: &reqwest::Client,
    endpoint: &Url,
    headers: &HeaderMap,
    timeout: Duration,
    body: String,
) -> Result<String, Failure> {
    let response = http
        .post(endpoint.clone())
        .timeout(timeout)
        .headers(headers.clone())
        .body(body)
        .send()
        .await
        .map_err(Failure::from_reqwest)?;
    let status = response.status();
    let text = response.text().await.map_err(Failure::from_reqwest)?;
    if status.is_success() {
        Ok(text)
    } else {
        Err(Failure::Status {
            status: status.as_u16(),
            body: text,
        })
    }
}

/// Why one attempt failed.
#[derive(Debug)]
pub(crate) enum Failure {
    Timeout,
    /// Connection refused, DNS failure: nothing answers at the address.
    Connect(String),
    /// The connection broke after it was made.
    Transport(String),
    Status {
        status: u16,
        body: String,
    },
}

impl Failure {
    fn from_reqwest(e: reqwest::Error) -> Failure {
        // The error's chain names the cause (e.g. "Connection refused"); reqwest never puts
        // header values in it.
        let mut detail = e.to_string();
        let mut source = std::error::Error::source(&e);
        while let Some(s) = source {
            detail.push_str(": ");
            detail.push_str(&s.to_string());
            source = s.source();
        }
        if e.is_timeout() {
            Failure::Timeout
        } else if e.is_connect() {
            Failure::Connect(detail)
        } else {
            Failure::Transport(detail)
        }
    }

    /// Timeouts, connection errors, 429 and 5xx may pass; other 4xx will fail the same way again.
    pub(crate) fn retryable(&self) -> bool {
        match self {
            Failure::Timeout | Failure::Connect(_) | Failure::Transport(_) => true,
            Failure::Status { status, .. } => *status == 429 || *status >= 500,
        }
    }

    pub(crate) fn summary(&self) -> String {
        match self {
            Failure::Timeout => "timeout".into(),
            Failure::Connect(d) => format!("connect: {d}"),
            Failure::Transport(d) => format!("transport: {d}"),
            Failure::Status { status, .. } => format!("HTTP {status}"),
        }
    }
}

/// A 400 body that blames the image (OpenAI "Invalid image", vLLM "cannot identify image file",
/// Anthropic "Image does not match the provided media type", Ollama "unsupported image format").
fn mentions_image_format(body: &str) -> bool {
    let b = body.to_ascii_lowercase();
    b.contains("image")
        && [
            "format",
            "media type",
            "media_type",
            "mime",
            "decode",
            "identify",
            "unsupported",
            "invalid image",
            "not supported",
        ]
        .iter()
        .any(|w| b.contains(w))
}

pub(crate) fn is_loopback(url: &Url) -> bool {
    let Some(host) = url.host_str() else {
        return false;
    };
    host.eq_ignore_ascii_case("localhost")
        || host
            .trim_start_matches('[')
            .trim_end_matches(']')
            .parse::<IpAddr>()
            .is_ok_and(|ip| ip.is_loopback())
}

pub(crate) fn dialect_headers(
    config: &VlmConfig,
    api_key: Option<&ApiKey>,
) -> Result<HeaderMap, VlmConfigError> {
    let mut headers = HeaderMap::new();
    headers.insert(CONTENT_TYPE, HeaderValue::from_static("application/json"));
    let secret = |value: String| -> Result<HeaderValue, VlmConfigError> {
        let mut v = HeaderValue::from_str(&value).map_err(|_| VlmConfigError::BadApiKey {
            var: config.api_key_env.clone().unwrap_or_default(),
        })?;
        v.set_sensitive(true);
        Ok(v)
    };
    match config.dialect {
        VlmDialect::OpenAiChat => {
            if let Some(ApiKey(key)) = api_key {
                headers.insert(AUTHORIZATION, secret(format!("Bearer {key}"))?);
            }
        }
        VlmDialect::AnthropicMessages => {
            headers.insert(
                HeaderName::from_static("anthropic-version"),
                HeaderValue::from_static(ANTHROPIC_VERSION),
            );
            if let Some(ApiKey(key)) = api_key {
                headers.insert(HeaderName::from_static("x-api-key"), secret(key.clone())?);
            }
        }
    }
    Ok(headers)
}

#[derive(Deserialize)]
struct ChatResponse {
    choices: Vec<ChatChoice>,
}

#[derive(Deserialize)]
struct ChatChoice {
    message: ChatMessage,
    #[serde(default)]
    finish_reason: Option<String>,
}

#[derive(Deserialize)]
struct ChatMessage {
    #[serde(default)]
    content: Option<ChatContent>,
}

/// Servers answer with a string; some newer ones with an array of text parts.
#[derive(Deserialize)]
#[serde(untagged)]
enum ChatContent {
    Text(String),
    Parts(Vec<TextBlock>),
}

#[derive(Deserialize)]
struct MessagesResponse {
    content: Vec<TextBlock>,
    #[serde(default)]
    stop_reason: Option<String>,
}

#[derive(Deserialize)]
struct TextBlock {
    #[serde(rename = "type", default)]
    kind: Option<String>,
    #[serde(default)]
    text: Option<String>,
}

fn concat_text(blocks: &[TextBlock]) -> String {
    blocks
        .iter()
        .filter(|b| b.kind.as_deref().is_none_or(|k| k == "text"))
        .filter_map(|b| b.text.as_deref())
        .collect()
}

/// `choices[0].message.content` and whether the answer was cut at max_tokens.
fn openai_answer(body: &str) -> Result<(String, bool), String> {
    let reply: ChatResponse =
        serde_json::from_str(body).map_err(|e| format!("not a chat completion: {e}"))?;
    let choice = reply
        .choices
        .into_iter()
        .next()
        .ok_or_else(|| "no choices".to_string())?;
    let text = match choice.message.content {
        Some(ChatContent::Text(t)) => t,
        Some(ChatContent::Parts(parts)) => concat_text(&parts),
        None => String::new(),
    };
    Ok((text, choice.finish_reason.as_deref() == Some("length")))
}

/// The concatenated text blocks and whether the answer was cut at max_tokens.
fn anthropic_answer(body: &str) -> Result<(String, bool), String> {
    let reply: MessagesResponse =
        serde_json::from_str(body).map_err(|e| format!("not a messages response: {e}"))?;
    Ok((
        concat_text(&reply.content),
        reply.stop_reason.as_deref() == Some("max_tokens"),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_extracted_per_dialect() {
        let s = r#"{"id":"x","choices":[{"index":0,"message":{"role":"assistant","content":"{\"boxes\":[]}"},"finish_reason":"stop"}]}"#;
        assert_eq!(openai_answer(s), Ok(("{\"boxes\":[]}".to_string(), false)));
        let parts = r#"{"choices":[{"message":{"content":[{"type":"text","text":"{\"bo"},{"type":"text","text":"xes\":[]}"}]},"finish_reason":"length"}]}"#;
        assert_eq!(
            openai_answer(parts),
            Ok(("{\"boxes\":[]}".to_string(), true))
        );
        assert!(openai_answer(r#"{"choices":[]}"#).is_err());
        assert!(openai_answer(r#"{"content":[]}"#).is_err());
        let a = r#"{"content":[{"type":"text","text":"{\"boxes\":"},{"type":"tool_use","id":"t"},{"type":"text","text":"[]}"}],"stop_reason":"end_turn"}"#;
        assert_eq!(
            anthropic_answer(a),
            Ok(("{\"boxes\":[]}".to_string(), false))
        );
        assert!(anthropic_answer(r#"{"choices":[]}"#).is_err());
    }

    #[test]
    fn image_refusals_are_recognised() {
        assert!(mentions_image_format(
            r#"{"type":"error","error":{"type":"invalid_request_error","message":"messages.0.content.0.image.source.base64: Image does not match the provided media type image/png"}}"#
        ));
        assert!(mentions_image_format(
            "cannot identify image file <_io.BytesIO object>"
        ));
        // The simulator's VLM refusing a JPEG (its OpenAI-style error body).
        assert!(mentions_image_format(
            r#"{"error":{"message":"JPEG images are refused: send PNG (data:image/png;base64,...)","type":"invalid_request_error","param":null,"code":"unsupported_image_format"}}"#
        ));
        assert!(!mentions_image_format(
            r#"{"error":{"message":"the request carries no text","type":"invalid_request_error","param":null,"code":"invalid_messages"}}"#
        ));
        assert!(!mentions_image_format(
            r#"{"error":"max_tokens must be positive"}"#
        ));
    }

    #[test]
    fn loopback_hosts_bypass_proxies() {
        for (url, want) in [
            ("http://127.0.0.1:8080/v1", true),
            ("http://localhost:1/v1", true),
            ("http://[::1]:9/v1", true),
            ("https://api.anthropic.com", false),
            ("http://10.0.0.2/v1", false),
        ] {
            assert_eq!(
                is_loopback(&Url::parse(url).unwrap_or_else(|e| panic!("{e}"))),
                want,
                "{url}"
            );
        }
    }

    #[test]
    fn config_checks() {
        let mut c = VlmConfig::new(VlmDialect::OpenAiChat, "http://127.0.0.1:1/v1/", "m");
        assert_eq!(
            c.endpoint().map(|u| u.to_string()).ok().as_deref(),
            Some("http://127.0.0.1:1/v1/chat/completions")
        );
        assert!(c.require_png().is_ok());
        c.image_format = FaceFormat::Jpeg { quality: 80 };
        let err = c
            .require_png()
            .err()
            .map(|e| e.to_string())
            .unwrap_or_default();
        assert!(err.contains("PNG"), "{err}");
        let a = VlmConfig::new(
            VlmDialect::AnthropicMessages,
            "https://api.anthropic.com",
            "m",
        );
        assert_eq!(
            a.endpoint().map(|u| u.to_string()).ok().as_deref(),
            Some("https://api.anthropic.com/v1/messages")
        );
        let ftp = VlmConfig::new(VlmDialect::OpenAiChat, "ftp://x/v1", "m");
        assert!(matches!(
            ftp.endpoint(),
            Err(VlmConfigError::BadBaseUrl { .. })
        ));
        let mut keyed = VlmConfig::new(VlmDialect::OpenAiChat, "http://127.0.0.1:1/v1", "m");
        keyed.api_key_env = Some("NO_SUCH_VAR_FOR_TEST".into());
        assert!(matches!(
            VlmClient::with_env(keyed.clone(), |_| None),
            Err(VlmConfigError::MissingApiKey { .. })
        ));
        assert!(matches!(
            VlmClient::with_env(keyed, |_| Some("bad\nkey".into())),
            Err(VlmConfigError::BadApiKey { .. })
        ));
    }
}
