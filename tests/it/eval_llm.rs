//! The LLM agent (`eval::agent::llm`) against a loopback stand-in model (tiny_http on an ephemeral
//! port) that speaks each dialect and replays a scripted conversation, with the real server binary
//! on a fixture scene behind it: the tool definitions and the system prompt the model is handed,
//! tool results carrying the ground result's text and its image, the calls the agent makes from the
//! stand-in's answers, the box published, the budget's last turn, and an HTTP 500 ending the
//! episode with a readable reason that never shows the key.

use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;

use embodied_nav_mcp::config::VlmDialect as Dialect;
use embodied_nav_mcp::eval::agent::llm::{LlmParams, run};
use embodied_nav_mcp::eval::agent::session::{AgentOptions, AgentSession};
use embodied_nav_mcp::eval::agent::{AgentKind, run_agent};
use embodied_nav_mcp::eval::episode::Ending;
use embodied_nav_mcp::mcp::server::INSTRUCTIONS;
use embodied_nav_mcp::perception::vlm_client::ApiKey;
use serde_json::{Value, json};

use crate::common::*;

const KEY: &str = "sk-test-llm-7c2e91d04b";
const QUESTION: &str = "Find the chair closest to the table.";

/// The ten tools, by hand.
const TEN: [&str; 10] = [
    "between",
    "drive_to",
    "expand_vocab",
    "explore",
    "farthest",
    "ground",
    "nearest",
    "orbit",
    "publish",
    "verify_present",
];

/// One request as the stand-in saw it.
#[derive(Debug, Clone)]
struct Seen {
    url: String,
    headers: Vec<(String, String)>,
    body: Value,
}

impl Seen {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(n, _)| n.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }
}

/// A scripted reply: the status and JSON body for the n-th request (0-based), given its body.
type Script = Box<dyn FnMut(usize, &Value) -> (u16, Value) + Send>;

/// The stand-in model server.
struct StandIn {
    base_url: String,
    seen: Arc<Mutex<Vec<Seen>>>,
    server: Arc<tiny_http::Server>,
    thread: Option<JoinHandle<()>>,
}

impl StandIn {
    fn start(dialect: Dialect, mut script: Script) -> StandIn {
        let server = Arc::new(tiny_http::Server::http("127.0.0.1:0").unwrap());
        let port = server.server_addr().to_ip().unwrap().port();
        let base_url = match dialect {
            Dialect::Anthropic => format!("http://127.0.0.1:{port}"),
            Dialect::Openai => format!("http://127.0.0.1:{port}/v1"),
        };
        let seen = Arc::new(Mutex::new(Vec::new()));
        let (s, log) = (server.clone(), seen.clone());
        let thread = std::thread::spawn(move || {
            let mut n = 0usize;
            while let Ok(mut request) = s.recv() {
                let mut text = String::new();
                request.as_reader().read_to_string(&mut text).ok();
                let body: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
                let headers = request
                    .headers()
                    .iter()
                    .map(|h| (h.field.as_str().to_string(), h.value.as_str().to_string()))
                    .collect();
                log.lock().unwrap().push(Seen {
                    url: request.url().to_string(),
                    headers,
                    body: body.clone(),
                });
                let (status, reply) = script(n, &body);
                n += 1;
                let response = tiny_http::Response::from_string(reply.to_string())
                    .with_status_code(status)
                    .with_header(
                        tiny_http::Header::from_bytes("Content-Type", "application/json").unwrap(),
                    );
                request.respond(response).ok();
            }
        });
        StandIn {
            base_url,
            seen,
            server,
            thread: Some(thread),
        }
    }

    fn seen(&self) -> Vec<Seen> {
        self.seen.lock().unwrap().clone()
    }
}

impl Drop for StandIn {
    fn drop(&mut self) {
        self.server.unblock();
        if let Some(t) = self.thread.take() {
            t.join().ok();
        }
    }
}

fn params(dialect: Dialect, base_url: &str) -> LlmParams {
    LlmParams {
        dialect,
        base_url: base_url.to_string(),
        model: "stand-in-model".into(),
        api_key_env: Some("EMBODIED_NAV_TEST_LLM_KEY".into()),
        api_key: ApiKey::new(KEY),
        max_turns: 8,
        retry_backoff_s: 0.01,
        ..LlmParams::default()
    }
}

// ---- the dialects, as the stand-in reads and writes them ----

/// The names of the tool definitions a request carries.
fn tool_names(body: &Value) -> Vec<String> {
    let mut names: Vec<String> = body["tools"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|t| {
                    t.get("name")
                        .or_else(|| t.get("function").and_then(|f| f.get("name")))
                        .and_then(Value::as_str)
                        .map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    names.sort();
    names
}

/// Whether every definition has the dialect's shape (a description and an object schema).
fn definitions_well_formed(dialect: Dialect, body: &Value) -> bool {
    body["tools"].as_array().is_some_and(|a| {
        a.iter().all(|t| match dialect {
            Dialect::Anthropic => {
                t["description"].as_str().is_some_and(|d| !d.is_empty())
                    && t["input_schema"]["type"] == "object"
            }
            Dialect::Openai => {
                t["type"] == "function"
                    && t["function"]["description"]
                        .as_str()
                        .is_some_and(|d| !d.is_empty())
                    && t["function"]["parameters"]["type"] == "object"
            }
        })
    })
}

fn system_of(dialect: Dialect, body: &Value) -> String {
    match dialect {
        Dialect::Anthropic => body["system"].as_str().unwrap_or("").to_string(),
        Dialect::Openai => {
            let m = &body["messages"][0];
            if m["role"] == "system" {
                m["content"].as_str().unwrap_or("").to_string()
            } else {
                String::new()
            }
        }
    }
}

/// The first user message's text.
fn first_user_text(dialect: Dialect, body: &Value) -> String {
    let i = match dialect {
        Dialect::Anthropic => 0,
        Dialect::Openai => 1,
    };
    let m = &body["messages"][i];
    if m["role"] == "user" {
        m["content"].as_str().unwrap_or("").to_string()
    } else {
        String::new()
    }
}

/// The tool result for call `id` in a request: its text and how many images came with it.
fn tool_result(dialect: Dialect, body: &Value, id: &str) -> Option<(String, usize)> {
    let messages = body["messages"].as_array()?;
    match dialect {
        Dialect::Anthropic => messages
            .iter()
            .filter(|m| m["role"] == "user")
            .filter_map(|m| m["content"].as_array())
            .flatten()
            .find(|b| b["type"] == "tool_result" && b["tool_use_id"] == id)
            .map(|b| {
                let blocks = b["content"].as_array().cloned().unwrap_or_default();
                let text = blocks
                    .iter()
                    .filter(|c| c["type"] == "text")
                    .filter_map(|c| c["text"].as_str())
                    .collect::<Vec<_>>()
                    .join("\n");
                let images = blocks
                    .iter()
                    .filter(|c| {
                        c["type"] == "image"
                            && c["source"]["type"] == "base64"
                            && c["source"]["media_type"]
                                .as_str()
                                .is_some_and(|t| t.starts_with("image/"))
                            && c["source"]["data"].as_str().is_some_and(|d| d.len() > 100)
                    })
                    .count();
                (text, images)
            }),
        Dialect::Openai => {
            let at = messages
                .iter()
                .position(|m| m["role"] == "tool" && m["tool_call_id"] == id)?;
            let text = messages[at]["content"].as_str().unwrap_or("").to_string();
            // The images follow the turn's tool messages in one user message, each after a text
            // part naming its call.
            let images = messages[at..]
                .iter()
                .find(|m| m["role"] == "user")
                .and_then(|m| m["content"].as_array())
                .map(|parts| {
                    parts
                        .windows(2)
                        .filter(|w| {
                            w[0]["text"].as_str().is_some_and(|t| t.contains(id))
                                && w[1]["type"] == "image_url"
                                && w[1]["image_url"]["url"]
                                    .as_str()
                                    .is_some_and(|u| u.starts_with("data:image/") && u.len() > 100)
                        })
                        .count()
                })
                .unwrap_or(0);
            Some((text, images))
        }
    }
}

/// A reply asking for `calls` (id, tool, arguments).
fn reply_calls(dialect: Dialect, calls: &[(&str, &str, Value)]) -> Value {
    match dialect {
        Dialect::Anthropic => {
            let mut content = vec![json!({"type": "text", "text": "Let me use the tools."})];
            content.extend(calls.iter().map(|(id, name, args)| {
                json!({"type": "tool_use", "id": id, "name": name, "input": args})
            }));
            json!({"id": "msg_x", "type": "message", "role": "assistant", "model": "stand-in-model",
                   "content": content, "stop_reason": "tool_use",
                   "usage": {"input_tokens": 10, "output_tokens": 10}})
        }
        Dialect::Openai => {
            let tool_calls: Vec<Value> = calls
                .iter()
                .map(|(id, name, args)| {
                    json!({"id": id, "type": "function",
                           "function": {"name": name, "arguments": args.to_string()}})
                })
                .collect();
            json!({"id": "chatcmpl-x", "object": "chat.completion", "model": "stand-in-model",
                   "choices": [{"index": 0, "message": {"role": "assistant", "content": null,
                                "tool_calls": tool_calls}, "finish_reason": "tool_calls"}]})
        }
    }
}

fn reply_text(dialect: Dialect, text: &str) -> Value {
    match dialect {
        Dialect::Anthropic => json!({"id": "msg_y", "type": "message", "role": "assistant",
            "content": [{"type": "text", "text": text}], "stop_reason": "end_turn"}),
        Dialect::Openai => json!({"id": "chatcmpl-y", "object": "chat.completion",
            "choices": [{"index": 0, "message": {"role": "assistant", "content": text},
                         "finish_reason": "stop"}]}),
    }
}

/// Handles of the candidates in a ground result's text whose label ends with `head`, measured
/// first.
fn handles_in(text: &str, head: &str) -> Vec<String> {
    let v: Value = serde_json::from_str(text).unwrap_or(Value::Null);
    candidates(&v, head)
}

fn refuse(why: &str) -> (u16, Value) {
    (
        400,
        json!({"error": {"type": "invalid_request_error", "message": format!("stand-in: {why}")}}),
    )
}

/// The scripted conversation: ground "chair" and "table" (two calls in one turn), then `nearest`
/// over the chairs it saw to the table, then `publish` of the handle nearest returned, then a text
/// answer (never asked for: the agent stops after the publish). Every reply checks the request
/// carries the results of the previous turn's calls. The calls it asked for go into `asked`.
fn publish_script(dialect: Dialect, asked: Arc<Mutex<Vec<(String, Value)>>>) -> Script {
    let mut chairs: Vec<String> = Vec::new();
    Box::new(move |n, body| {
        let ask = |calls: &[(&str, &str, Value)]| {
            let mut a = asked.lock().unwrap();
            for (_, tool, args) in calls {
                a.push((tool.to_string(), args.clone()));
            }
            (200, reply_calls(dialect, calls))
        };
        match n {
            0 => ask(&[
                ("call_1", "ground", json!({"phrase": "chair"})),
                ("call_2", "ground", json!({"phrase": "table"})),
            ]),
            1 => {
                let Some((chair_text, chair_images)) = tool_result(dialect, body, "call_1") else {
                    return refuse("no tool result for call_1");
                };
                let Some((table_text, _)) = tool_result(dialect, body, "call_2") else {
                    return refuse("no tool result for call_2");
                };
                if chair_images == 0 {
                    return refuse("the ground result came without its image");
                }
                chairs = handles_in(&chair_text, "chair");
                let tables = handles_in(&table_text, "table");
                if chairs.is_empty() || tables.is_empty() {
                    return refuse(&format!("no chair or table in {chair_text} / {table_text}"));
                }
                ask(&[(
                    "call_3",
                    "nearest",
                    json!({"candidates": chairs, "anchor": tables[0]}),
                )])
            }
            2 => {
                let Some((text, _)) = tool_result(dialect, body, "call_3") else {
                    return refuse("no tool result for call_3");
                };
                let v: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
                let Some(h) = v["handle"]
                    .as_str()
                    .filter(|h| chairs.iter().any(|c| c == h))
                else {
                    return refuse(&format!("nearest gave no chair handle: {text}"));
                };
                ask(&[("call_4", "publish", json!({"handles": [h]}))])
            }
            _ => (200, reply_text(dialect, "I published the chair.")),
        }
    })
}

fn publish_flow(dialect: Dialect) {
    let asked = Arc::new(Mutex::new(Vec::new()));
    let standin = StandIn::start(dialect, publish_script(dialect, asked.clone()));
    let p = params(dialect, &standin.base_url);
    runtime().block_on(async {
        let server = serve_sim("flat.json", &[]).await;
        let mut session = AgentSession::new(server, AgentOptions::default());
        // Through the runner's entry point, as the runner will call it.
        let outcome = run_agent(&AgentKind::Llm(p), &mut session, QUESTION).await;
        let seen = standin.seen();
        assert_eq!(outcome.ending, Ending::Agent, "{outcome:?}");
        // Three requests: the agent stopped after the publish the server accepted.
        assert_eq!(seen.len(), 3, "{outcome:?}");

        // The calls recorded are exactly the ones the stand-in asked for, all served.
        let asked = asked.lock().unwrap().clone();
        let made: Vec<(String, Value)> = session
            .calls
            .iter()
            .map(|c| (c.tool.clone(), c.arguments.clone()))
            .collect();
        assert_eq!(made, asked);
        let tools: Vec<&str> = made.iter().map(|(t, _)| t.as_str()).collect();
        assert_eq!(tools, ["ground", "ground", "nearest", "publish"]);
        assert!(
            session.calls.iter().all(|c| c.refused.is_none()),
            "{:?}",
            session.calls
        );

        // The published box: a chair-sized box on the floor.
        let b = outcome.answer.marker.expect("a box was published");
        assert!(b.size.iter().all(|s| *s > 0.1 && *s < 2.0), "{b:?}");
        assert!(b.centre[2] > 0.0 && b.centre[2] < 1.5, "{b:?}");
        assert_eq!(outcome.answer.count, None);

        // What the model was handed.
        let first = &seen[0];
        match dialect {
            Dialect::Anthropic => {
                assert_eq!(first.url, "/v1/messages");
                assert_eq!(first.header("x-api-key"), Some(KEY));
                assert_eq!(first.header("anthropic-version"), Some("2023-06-01"));
            }
            Dialect::Openai => {
                assert_eq!(first.url, "/v1/chat/completions");
                assert_eq!(
                    first.header("authorization"),
                    Some(format!("Bearer {KEY}").as_str())
                );
            }
        }
        assert_eq!(first.body["model"], "stand-in-model");
        assert_eq!(first.body["temperature"], 0.0);
        assert_eq!(tool_names(&first.body), TEN);
        assert!(definitions_well_formed(dialect, &first.body));
        let system = system_of(dialect, &first.body);
        assert!(system.contains(INSTRUCTIONS), "{system}");
        assert!(system.contains("you propose semantics, geometry decides metrics"));
        assert!(system.contains("publish"));
        assert_eq!(first_user_text(dialect, &first.body), QUESTION);

        // The results went back with the ground result's text (its candidates) and image.
        let (text, images) = tool_result(dialect, &seen[1].body, "call_1").unwrap();
        assert!(!handles_in(&text, "chair").is_empty(), "{text}");
        assert_eq!(images, 1);
        let (text, _) = tool_result(dialect, &seen[2].body, "call_3").unwrap();
        assert!(text.contains("\"handle\""), "{text}");
        // The whole history goes back each time: the second request still has call_1's result.
        assert!(tool_result(dialect, &seen[2].body, "call_1").is_some());

        session.server.shutdown().await.ok();
    });
}

#[test]
fn anthropic_dialect_grounds_compares_and_publishes() {
    publish_flow(Dialect::Anthropic);
}

#[test]
fn openai_dialect_grounds_compares_and_publishes() {
    publish_flow(Dialect::Openai);
}

/// `no_tools` takes explore, expand_vocab and verify_present out of the definitions; a text answer
/// with no tool call ends the episode as the agent's own ending.
#[test]
fn no_tools_offers_seven_tools_and_a_text_answer_ends_the_episode() {
    for dialect in [Dialect::Anthropic, Dialect::Openai] {
        let standin = StandIn::start(
            dialect,
            Box::new(move |_, _| (200, reply_text(dialect, "I cannot tell from here."))),
        );
        let p = params(dialect, &standin.base_url);
        runtime().block_on(async {
            let server = serve_sim("flat.json", &[]).await;
            let options = AgentOptions {
                no_tools: true,
                ..AgentOptions::default()
            };
            let mut session = AgentSession::new(server, options);
            let outcome = run(&mut session, QUESTION, &p).await;
            assert_eq!(outcome.ending, Ending::Agent, "{outcome:?}");
            assert!(session.calls.is_empty());
            assert_eq!(outcome.answer.marker, None);
            let seen = standin.seen();
            assert_eq!(seen.len(), 1);
            assert_eq!(
                tool_names(&seen[0].body),
                [
                    "between", "drive_to", "farthest", "ground", "nearest", "orbit", "publish"
                ]
            );
            session.server.shutdown().await.ok();
        });
    }
}

/// With a 10 s budget and 4 s think time the third call is refused `question_budget_spent`; the
/// model is told and offered publish alone, publishes a chair it saw, and the episode ends by the
/// budget with that box.
#[test]
fn the_budget_ends_the_episode_after_a_last_publish() {
    let dialect = Dialect::Anthropic;
    let config = std::env::temp_dir().join(format!("eval_llm_budget_{}.toml", std::process::id()));
    std::fs::write(
        &config,
        "[budget]\nquestion_s = 10.0\nnavigation_cutoff_s = 9.0\n",
    )
    .unwrap();
    let mut chairs: Vec<String> = Vec::new();
    let standin = StandIn::start(
        dialect,
        Box::new(move |n, body| {
            let ground =
                |id: &str| reply_calls(dialect, &[(id, "ground", json!({"phrase": "chair"}))]);
            match n {
                0 => (200, ground("g1")),
                1 => {
                    chairs = tool_result(dialect, body, "g1")
                        .map(|(t, _)| handles_in(&t, "chair"))
                        .unwrap_or_default();
                    (200, ground("g2"))
                }
                2 => (200, ground("g3")),
                3 => {
                    let refused = tool_result(dialect, body, "g3")
                        .is_some_and(|(t, _)| t.contains("question_budget_spent"));
                    if !refused || tool_names(body) != ["publish"] || chairs.is_empty() {
                        return refuse("expected the budget refusal and publish alone");
                    }
                    (
                        200,
                        reply_calls(
                            dialect,
                            &[("p1", "publish", json!({"handles": [chairs[0]]}))],
                        ),
                    )
                }
                _ => refuse("no request was expected after the last publish"),
            }
        }),
    );
    let p = params(dialect, &standin.base_url);
    let config_arg = config.display().to_string();
    runtime().block_on(async {
        let server = serve_sim("flat.json", &["--think-time", "4", "--config", &config_arg]).await;
        let mut session = AgentSession::new(server, AgentOptions::default());
        let outcome = run(&mut session, QUESTION, &p).await;
        assert_eq!(outcome.ending, Ending::Budget, "{outcome:?}");
        assert!(outcome.answer.marker.is_some(), "{outcome:?}");
        let refused: Vec<Option<&str>> =
            session.calls.iter().map(|c| c.refused.as_deref()).collect();
        assert_eq!(refused, [None, None, Some("question_budget_spent"), None]);
        assert_eq!(session.calls[3].tool, "publish");
        assert_eq!(standin.seen().len(), 4);
        session.server.shutdown().await.ok();
    });
    std::fs::remove_file(&config).ok();
}

/// An HTTP 500 (retried once, as 5xx may pass) ends the episode as GaveUp with the status and the
/// body's message; the key the body echoes is redacted; nothing was called.
#[test]
fn an_http_500_gives_up_with_a_readable_reason_and_no_key() {
    for dialect in [Dialect::Openai, Dialect::Anthropic] {
        let standin = StandIn::start(
            dialect,
            Box::new(|_, _| {
                (
                    500,
                    json!({"error": {"type": "api_error",
                                     "message": format!("the stand-in broke while serving key {KEY}")}}),
                )
            }),
        );
        let p = LlmParams {
            max_retries: 1,
            ..params(dialect, &standin.base_url)
        };
        runtime().block_on(async {
            let server = serve_sim("flat.json", &[]).await;
            let mut session = AgentSession::new(server, AgentOptions::default());
            let outcome = run(&mut session, QUESTION, &p).await;
            let Ending::GaveUp { reason } = &outcome.ending else {
                panic!("{outcome:?}");
            };
            assert!(reason.contains("HTTP 500"), "{reason}");
            assert!(reason.contains("the stand-in broke"), "{reason}");
            assert!(reason.contains("2 attempts"), "{reason}");
            assert!(reason.contains("<redacted>"), "{reason}");
            assert!(!reason.contains(KEY), "{reason}");
            assert!(session.calls.is_empty());
            assert_eq!(standin.seen().len(), 2);
            session.server.shutdown().await.ok();
        });
    }
}

/// A key variable that is unset ends the episode before any request, naming the variable.
#[test]
fn a_missing_key_gives_up_naming_the_variable() {
    let standin = StandIn::start(
        Dialect::Openai,
        Box::new(|_, _| refuse("no request expected")),
    );
    let p = LlmParams {
        api_key: None,
        api_key_env: Some("EMBODIED_NAV_TEST_LLM_KEY_NEVER_SET".into()),
        ..params(Dialect::Openai, &standin.base_url)
    };
    runtime().block_on(async {
        let server = serve_sim("flat.json", &[]).await;
        let mut session = AgentSession::new(server, AgentOptions::default());
        let outcome = run(&mut session, QUESTION, &p).await;
        let Ending::GaveUp { reason } = &outcome.ending else {
            panic!("{outcome:?}");
        };
        assert!(
            reason.contains("EMBODIED_NAV_TEST_LLM_KEY_NEVER_SET"),
            "{reason}"
        );
        assert!(standin.seen().is_empty());
        session.server.shutdown().await.ok();
    });
}
