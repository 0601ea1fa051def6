//! The HTTP VLM client against scripted servers on 127.0.0.1 (tiny_http on an ephemeral port):
//! both dialects' request shapes, retries and their limits, every refusal code, and the API key
//! kept out of Debug output and logs.

use std::io::Write;
use std::net::TcpListener;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use base64::Engine as _;
use base64::engine::general_purpose::STANDARD as BASE64;
use embodied_nav_mcp::contract::Image;
use embodied_nav_mcp::contract::vlm::{grounding_prompt, phrase_of_prompt};
use embodied_nav_mcp::perception::faces::{EncodedFace, Face, FaceFormat, FaceParams, faces};
use embodied_nav_mcp::perception::grounder::{GroundError, Grounder};
use embodied_nav_mcp::perception::vlm_client::{VlmClient, VlmConfig, VlmDialect};
use serde_json::Value;

const KEY_VAR: &str = "EMBODIED_NAV_TEST_VLM_KEY";
const KEY: &str = "sk-test-5f1c9a0b7e3d";
const FACE_PX: u32 = 64;

/// One scripted answer.
#[derive(Clone)]
struct Reply {
    status: u16,
    body: String,
    delay: Duration,
}

impl Reply {
    fn new(status: u16, body: impl Into<String>) -> Reply {
        Reply {
            status,
            body: body.into(),
            delay: Duration::ZERO,
        }
    }
    fn after(mut self, delay: Duration) -> Reply {
        self.delay = delay;
        self
    }
}

/// One request as the server saw it.
#[derive(Debug, Clone)]
struct Recorded {
    method: String,
    url: String,
    headers: Vec<(String, String)>,
    body: String,
}

impl Recorded {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
    fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or(Value::Null)
    }
}

/// A loopback HTTP server answering the n-th request with the n-th reply (the last one repeats),
/// each on its own thread so a slow reply does not hold the next request.
struct Scripted {
    base_url: String,
    server: Arc<tiny_http::Server>,
    requests: Arc<Mutex<Vec<Recorded>>>,
    stopped: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl Scripted {
    fn start(replies: Vec<Reply>) -> Scripted {
        let server =
            Arc::new(tiny_http::Server::http("127.0.0.1:0").unwrap_or_else(|e| panic!("{e}")));
        let addr = server
            .server_addr()
            .to_ip()
            .unwrap_or_else(|| panic!("not an IP listener"));
        let requests = Arc::new(Mutex::new(Vec::new()));
        let stopped = Arc::new(AtomicBool::new(false));
        let thread = {
            let (server, requests, stopped) = (server.clone(), requests.clone(), stopped.clone());
            std::thread::spawn(move || {
                loop {
                    let mut rq = match server.recv() {
                        Ok(rq) => rq,
                        Err(_) if stopped.load(Ordering::SeqCst) => break,
                        Err(_) => continue,
                    };
                    let mut body = String::new();
                    let _ = rq.as_reader().read_to_string(&mut body);
                    let n = {
                        let mut log = requests.lock().unwrap_or_else(|e| e.into_inner());
                        log.push(Recorded {
                            method: rq.method().to_string(),
                            url: rq.url().to_string(),
                            headers: rq
                                .headers()
                                .iter()
                                .map(|h| (h.field.as_str().to_string(), h.value.to_string()))
                                .collect(),
                            body,
                        });
                        log.len() - 1
                    };
                    let reply = replies[n.min(replies.len() - 1)].clone();
                    std::thread::spawn(move || {
                        std::thread::sleep(reply.delay);
                        let header =
                            tiny_http::Header::from_bytes("Content-Type", "application/json");
                        let mut response = tiny_http::Response::from_string(reply.body)
                            .with_status_code(reply.status);
                        if let Ok(h) = header {
                            response = response.with_header(h);
                        }
                        // The client may have given up (timeout tests): ignore a broken pipe.
                        let _ = rq.respond(response);
                    });
                }
            })
        };
        Scripted {
            base_url: format!("http://{addr}"),
            server,
            requests,
            stopped,
            thread: Some(thread),
        }
    }

    fn requests(&self) -> Vec<Recorded> {
        self.requests
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

impl Drop for Scripted {
    fn drop(&mut self) {
        self.stopped.store(true, Ordering::SeqCst);
        self.server.unblock();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A challenge-sized panorama with a colour gradient, cut into small faces.
fn test_face() -> Face {
    let (w, h) = (1920u32, 640u32);
    let mut rgb = Vec::with_capacity((w * h * 3) as usize);
    for row in 0..h {
        for col in 0..w {
            rgb.extend_from_slice(&[
                (col % 256) as u8,
                (row % 256) as u8,
                ((col / 8) % 256) as u8,
            ]);
        }
    }
    let pano = Image {
        width: w,
        height: h,
        rgb,
    };
    let params = FaceParams {
        size_px: FACE_PX,
        ..FaceParams::default()
    };
    let mut cut = faces(&pano, &params).unwrap_or_else(|e| panic!("{e}"));
    cut.swap_remove(1)
}

fn encoded(face: &Face) -> EncodedFace {
    face.encode(FaceFormat::Png)
        .unwrap_or_else(|e| panic!("{e}"))
}

fn config(dialect: VlmDialect, base_url: &str) -> VlmConfig {
    let mut c = VlmConfig::new(dialect, base_url, "test-vl-model");
    c.api_key_env = Some(KEY_VAR.into());
    // Fast retries keep the suite short; the default backoff is exercised where timing matters.
    c.initial_backoff = Duration::from_millis(20);
    c
}

fn client(config: VlmConfig) -> VlmClient {
    VlmClient::with_env(config, |var| (var == KEY_VAR).then(|| KEY.to_string()))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn openai_reply(content: &str) -> String {
    serde_json::json!({
        "id": "chatcmpl-1",
        "object": "chat.completion",
        "choices": [{"index": 0, "message": {"role": "assistant", "content": content}, "finish_reason": "stop"}],
    })
    .to_string()
}

const CHAIR: &str = r#"{"boxes": [{"label": "chair", "bbox_2d": [4, 6, 30, 50], "confidence": 0.8, "distance_m": 3.5}]}"#;

/// Decode a PNG and compare it with the face it should be.
fn assert_png_is_face(png_base64: &str, face: &Face) {
    let png = BASE64
        .decode(png_base64)
        .unwrap_or_else(|e| panic!("base64: {e}"));
    let img = image::load_from_memory_with_format(&png, image::ImageFormat::Png)
        .unwrap_or_else(|e| panic!("png: {e}"))
        .to_rgb8();
    assert_eq!((img.width(), img.height()), (FACE_PX, FACE_PX));
    assert_eq!(img.as_raw(), &face.rgb, "the sent image is not the face");
}

#[tokio::test]
async fn openai_dialect_sends_the_face_and_parses_the_boxes() {
    let server = Scripted::start(vec![Reply::new(
        200,
        openai_reply(&format!("```json\n{CHAIR}\n```")),
    )]);
    let vlm = client(config(
        VlmDialect::OpenAiChat,
        &format!("{}/v1", server.base_url),
    ));
    let face = test_face();
    let boxes = vlm
        .ground("the red chair by the window", &encoded(&face))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(boxes.len(), 1);
    assert_eq!(boxes[0].label, "chair");
    assert_eq!(boxes[0].bbox_2d, [4.0, 6.0, 30.0, 50.0]);
    assert_eq!(boxes[0].distance_m, Some(3.5));

    let requests = server.requests();
    assert_eq!(requests.len(), 1);
    let rq = &requests[0];
    assert_eq!(rq.method, "POST");
    assert_eq!(rq.url, "/v1/chat/completions");
    assert_eq!(
        rq.header("authorization"),
        Some(format!("Bearer {KEY}").as_str())
    );
    assert_eq!(rq.header("content-type"), Some("application/json"));
    let body = rq.json();
    assert_eq!(body["model"], "test-vl-model");
    assert_eq!(body["temperature"], 0);
    assert_eq!(body["max_tokens"], 1024);
    let messages = body["messages"].as_array().cloned().unwrap_or_default();
    assert_eq!(messages.len(), 1);
    assert_eq!(messages[0]["role"], "user");
    let content = messages[0]["content"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(content.len(), 2);
    assert_eq!(content[0]["type"], "text");
    let prompt = content[0]["text"].as_str().unwrap_or_default();
    assert_eq!(
        prompt,
        grounding_prompt("the red chair by the window", FACE_PX, FACE_PX)
    );
    assert_eq!(
        phrase_of_prompt(prompt),
        Some("the red chair by the window")
    );
    assert_eq!(content[1]["type"], "image_url");
    let url = content[1]["image_url"]["url"].as_str().unwrap_or_default();
    let data = url
        .strip_prefix("data:image/png;base64,")
        .unwrap_or_else(|| panic!("not a PNG data URL: {}", &url[..url.len().min(40)]));
    assert_png_is_face(data, &face);
}

#[tokio::test]
async fn anthropic_dialect_sends_headers_and_concatenates_text_blocks() {
    let (head, tail) = CHAIR.split_at(20);
    let reply = serde_json::json!({
        "id": "msg_1",
        "type": "message",
        "role": "assistant",
        "content": [{"type": "text", "text": head}, {"type": "text", "text": tail}],
        "stop_reason": "end_turn",
    });
    let server = Scripted::start(vec![Reply::new(200, reply.to_string())]);
    let vlm = client(config(VlmDialect::AnthropicMessages, &server.base_url));
    let face = test_face();
    let boxes = vlm
        .ground("chair", &encoded(&face))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(boxes.len(), 1);
    assert_eq!(boxes[0].label, "chair");

    let requests = server.requests();
    assert_eq!(requests.len(), 1);
    let rq = &requests[0];
    assert_eq!(rq.method, "POST");
    assert_eq!(rq.url, "/v1/messages");
    assert_eq!(rq.header("x-api-key"), Some(KEY));
    assert_eq!(rq.header("anthropic-version"), Some("2023-06-01"));
    assert_eq!(rq.header("authorization"), None);
    let body = rq.json();
    assert_eq!(body["model"], "test-vl-model");
    assert_eq!(body["max_tokens"], 1024);
    let content = body["messages"][0]["content"]
        .as_array()
        .cloned()
        .unwrap_or_default();
    assert_eq!(body["messages"][0]["role"], "user");
    assert_eq!(content.len(), 2);
    assert_eq!(content[0]["type"], "image");
    assert_eq!(content[0]["source"]["type"], "base64");
    assert_eq!(content[0]["source"]["media_type"], "image/png");
    assert_png_is_face(
        content[0]["source"]["data"].as_str().unwrap_or_default(),
        &face,
    );
    assert_eq!(content[1]["type"], "text");
    assert_eq!(
        content[1]["text"].as_str(),
        Some(grounding_prompt("chair", FACE_PX, FACE_PX).as_str())
    );
}

#[tokio::test]
async fn jpeg_faces_are_sent_as_jpeg() {
    let server = Scripted::start(vec![Reply::new(200, openai_reply(r#"{"boxes": []}"#))]);
    let mut c = config(VlmDialect::OpenAiChat, &format!("{}/v1", server.base_url));
    c.image_format = FaceFormat::Jpeg { quality: 85 };
    let vlm = client(c);
    assert_eq!(vlm.face_format(), FaceFormat::Jpeg { quality: 85 });
    let face = vlm.encode(&test_face()).unwrap_or_else(|e| panic!("{e}"));
    let boxes = vlm
        .ground("lamp", &face)
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(boxes.is_empty());
    let body = server.requests()[0].json();
    let url = body["messages"][0]["content"][1]["image_url"]["url"]
        .as_str()
        .unwrap_or_default();
    let data = url
        .strip_prefix("data:image/jpeg;base64,")
        .unwrap_or_default();
    let jpeg = BASE64.decode(data).unwrap_or_default();
    let img = image::load_from_memory_with_format(&jpeg, image::ImageFormat::Jpeg);
    assert!(img.is_ok_and(|i| i.width() == FACE_PX));
}

#[tokio::test]
async fn a_server_slower_than_the_timeout_is_vlm_timeout_after_the_retries() {
    let server = Scripted::start(vec![
        Reply::new(200, openai_reply(CHAIR)).after(Duration::from_millis(1500)),
    ]);
    let mut c = config(VlmDialect::OpenAiChat, &format!("{}/v1", server.base_url));
    c.timeout = Duration::from_secs(1);
    let vlm = client(c);
    let started = Instant::now();
    let err = vlm.ground("chair", &encoded(&test_face())).await.err();
    let elapsed = started.elapsed();
    let Some(err) = err else {
        panic!("a slow server answered in time")
    };
    assert_eq!(err.code(), "vlm_timeout", "{err}");
    assert!(
        matches!(
            err,
            GroundError::Timeout {
                attempts: 3,
                timeout_ms: 1000
            }
        ),
        "{err:?}"
    );
    assert_eq!(server.requests().len(), 3, "1 attempt + 2 retries");
    assert!(
        elapsed >= Duration::from_secs(3),
        "three 1 s timeouts took {elapsed:?}"
    );
    assert!(elapsed < Duration::from_secs(6), "{elapsed:?}");
}

#[tokio::test]
async fn a_500_then_success_is_retried_with_the_default_backoff() {
    let server = Scripted::start(vec![
        Reply::new(500, r#"{"error": "CUDA out of memory"}"#),
        Reply::new(200, openai_reply(CHAIR)),
    ]);
    let mut c = config(VlmDialect::OpenAiChat, &format!("{}/v1", server.base_url));
    c.initial_backoff = VlmConfig::new(VlmDialect::OpenAiChat, "", "").initial_backoff;
    assert_eq!(c.initial_backoff, Duration::from_millis(500));
    let vlm = client(c);
    let started = Instant::now();
    let boxes = vlm
        .ground("chair", &encoded(&test_face()))
        .await
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(boxes.len(), 1);
    assert_eq!(server.requests().len(), 2);
    assert!(
        started.elapsed() >= Duration::from_millis(500),
        "no backoff: {:?}",
        started.elapsed()
    );
}

#[tokio::test]
async fn a_500_forever_is_vlm_http_error_after_backoffs_that_double() {
    let server = Scripted::start(vec![Reply::new(503, "upstream model is loading")]);
    let mut c = config(VlmDialect::OpenAiChat, &format!("{}/v1", server.base_url));
    c.initial_backoff = Duration::from_millis(200);
    let vlm = client(c);
    let started = Instant::now();
    let err = vlm.ground("chair", &encoded(&test_face())).await.err();
    let elapsed = started.elapsed();
    let Some(err) = err else {
        panic!("503 forever succeeded")
    };
    assert_eq!(err.code(), "vlm_http_error");
    let GroundError::Http {
        status,
        body_excerpt,
        attempts,
    } = &err
    else {
        panic!("{err:?}")
    };
    assert_eq!((*status, *attempts), (503, 3));
    assert!(body_excerpt.contains("upstream model is loading"));
    assert_eq!(server.requests().len(), 3);
    // 200 ms, then 400 ms.
    assert!(elapsed >= Duration::from_millis(600), "{elapsed:?}");
}

#[tokio::test]
async fn a_429_is_retried() {
    let server = Scripted::start(vec![
        Reply::new(429, r#"{"error": "rate limit"}"#),
        Reply::new(200, openai_reply(CHAIR)),
    ]);
    let vlm = client(config(
        VlmDialect::OpenAiChat,
        &format!("{}/v1", server.base_url),
    ));
    assert!(vlm.ground("chair", &encoded(&test_face())).await.is_ok());
    assert_eq!(server.requests().len(), 2);
}

#[tokio::test]
async fn a_4xx_is_not_retried() {
    for (status, body, code) in [
        (
            400,
            r#"{"error": {"message": "max_tokens is too large"}}"#,
            "vlm_http_error",
        ),
        (401, r#"{"error": "invalid api key"}"#, "vlm_http_error"),
        (
            400,
            r#"{"type":"error","error":{"type":"invalid_request_error","message":"Image does not match the provided media type image/png"}}"#,
            "vlm_refused_image",
        ),
    ] {
        let server = Scripted::start(vec![
            Reply::new(status, body),
            Reply::new(200, openai_reply(CHAIR)),
        ]);
        let vlm = client(config(VlmDialect::AnthropicMessages, &server.base_url));
        let err = vlm.ground("chair", &encoded(&test_face())).await.err();
        let Some(err) = err else {
            panic!("HTTP {status} succeeded")
        };
        assert_eq!(err.code(), code, "HTTP {status}: {err}");
        assert_eq!(server.requests().len(), 1, "HTTP {status} was retried");
        if code == "vlm_refused_image" {
            assert!(
                matches!(&err, GroundError::RefusedImage { media_type, .. } if media_type == "image/png")
            );
        }
    }
}

#[tokio::test]
async fn an_answer_that_is_not_the_box_format_is_vlm_malformed() {
    for content in [
        "I can see a chair on the left side of the image.",
        r#"{"boxes": [{"label": "chair", "bbox_2d": [1, 2, 3], "confidence": 0.5}]}"#,
        r#"{"boxes": [{"label": "chair", "bbox_2d": [1, 2, 3, 4], "confidence": 7}]}"#,
        r#"{"objects": []}"#,
    ] {
        let server = Scripted::start(vec![Reply::new(200, openai_reply(content))]);
        let vlm = client(config(
            VlmDialect::OpenAiChat,
            &format!("{}/v1", server.base_url),
        ));
        let err = vlm.ground("chair", &encoded(&test_face())).await.err();
        let Some(err) = err else {
            panic!("{content} was accepted")
        };
        assert_eq!(err.code(), "vlm_malformed", "{content}: {err}");
        assert_eq!(server.requests().len(), 1, "a malformed answer was retried");
    }
    // A reply that is not a chat completion at all is the server's fault, not the model's.
    let server = Scripted::start(vec![Reply::new(200, "<html>proxy login</html>")]);
    let vlm = client(config(
        VlmDialect::OpenAiChat,
        &format!("{}/v1", server.base_url),
    ));
    let err = vlm.ground("chair", &encoded(&test_face())).await.err();
    assert_eq!(err.map(|e| e.code()), Some("vlm_bad_response"));
}

#[tokio::test]
async fn boxes_outside_the_face_are_vlm_box_out_of_image() {
    for bbox in ["[0, 0, 65, 10]", "[10, 10, 5, 20]", "[-1, 0, 10, 10]"] {
        let content =
            format!(r#"{{"boxes": [{{"label": "chair", "bbox_2d": {bbox}, "confidence": 0.5}}]}}"#);
        let server = Scripted::start(vec![Reply::new(200, openai_reply(&content))]);
        let vlm = client(config(
            VlmDialect::OpenAiChat,
            &format!("{}/v1", server.base_url),
        ));
        let err = vlm.ground("chair", &encoded(&test_face())).await.err();
        let Some(err) = err else {
            panic!("{bbox} was accepted")
        };
        assert_eq!(err.code(), "vlm_box_out_of_image", "{bbox}: {err}");
        assert!(matches!(
            err,
            GroundError::BoxOutOfImage {
                width: FACE_PX,
                height: FACE_PX,
                ..
            }
        ));
    }
}

#[tokio::test]
async fn a_refused_connection_is_vlm_unreachable_after_the_retries() {
    let port = {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap_or_else(|e| panic!("{e}"));
        listener
            .local_addr()
            .map(|a| a.port())
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let vlm = client(config(
        VlmDialect::OpenAiChat,
        &format!("http://127.0.0.1:{port}/v1"),
    ));
    let err = vlm.ground("chair", &encoded(&test_face())).await.err();
    let Some(err) = err else {
        panic!("a closed port answered")
    };
    assert_eq!(err.code(), "vlm_unreachable", "{err}");
    assert!(
        matches!(err, GroundError::Unreachable { attempts: 3, .. }),
        "{err:?}"
    );
    assert!(!err.hint().is_empty());
}

/// Collects everything the subscriber writes.
#[derive(Clone, Default)]
struct LogBuffer(Arc<Mutex<Vec<u8>>>);

impl Write for LogBuffer {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend_from_slice(buf);
        Ok(buf.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}

#[test]
fn the_api_key_is_sent_but_never_in_debug_output_errors_or_logs() {
    let logs = LogBuffer::default();
    let writer = logs.clone();
    let subscriber = tracing_subscriber::fmt()
        .with_max_level(tracing::Level::TRACE)
        .with_ansi(false)
        .with_writer(move || writer.clone())
        .finish();
    // A server that echoes the key back in its error body must not leak it either.
    let server = Scripted::start(vec![
        Reply::new(200, openai_reply(CHAIR)),
        Reply::new(
            403,
            format!(r#"{{"error": "key {KEY} is not allowed to use this model"}}"#),
        ),
    ]);
    for dialect in [VlmDialect::OpenAiChat, VlmDialect::AnthropicMessages] {
        assert!(!format!("{:?}", config(dialect, "http://127.0.0.1:1")).contains(KEY));
    }
    let vlm = client(config(
        VlmDialect::OpenAiChat,
        &format!("{}/v1", server.base_url),
    ));
    let debug = format!("{vlm:?}");
    assert!(!debug.contains(KEY), "{debug}");
    assert!(
        debug.contains("redacted") && debug.contains(KEY_VAR),
        "{debug}"
    );

    let face = encoded(&test_face());
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    let (first, second) = tracing::subscriber::with_default(subscriber, || {
        runtime.block_on(async {
            (
                vlm.ground("chair", &face).await,
                vlm.ground("chair", &face).await,
            )
        })
    });
    assert!(first.is_ok(), "{first:?}");
    let Err(err) = second else {
        panic!("403 succeeded")
    };
    assert_eq!(err.code(), "vlm_http_error");
    assert!(!err.to_string().contains(KEY), "{err}");
    assert!(!format!("{err:?}").contains(KEY), "{err:?}");
    assert!(err.to_string().contains("<redacted>"), "{err}");

    let requests = server.requests();
    assert_eq!(requests.len(), 2);
    let bearer = format!("Bearer {KEY}");
    assert!(
        requests
            .iter()
            .all(|r| r.header("authorization") == Some(bearer.as_str()))
    );
    let text =
        String::from_utf8_lossy(&logs.0.lock().unwrap_or_else(|e| e.into_inner())).to_string();
    assert!(
        text.contains("VLM request"),
        "the log capture saw nothing: {text}"
    );
    assert!(text.contains("VLM grounding failed"), "{text}");
    assert!(!text.contains(KEY), "the key is in the logs");
}

#[test]
fn a_missing_key_variable_is_a_config_error_naming_it() {
    let c = config(VlmDialect::AnthropicMessages, "https://api.anthropic.com");
    let err = VlmClient::with_env(c, |_| None)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(err.contains(KEY_VAR), "{err}");
}
