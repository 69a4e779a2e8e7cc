//! The LLM interpreter against a local HTTP server that each test starts
//! itself (127.0.0.1, one connection, no network): a good tool call, a
//! question, malformed JSON, a refusal, a time-out, a target of 150 %, an
//! HTTP error that echoes the key. Each ends in a pour inside the limits or
//! in a clear message and no pour, and no message carries the key.

use launch::llm::{ApiKey, LlmConfig, LlmInterpreter};
use launch::words::{Catalogue, ContainerInfo, ControllerLimits, Defaults, Interpretation};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpListener;
use std::sync::mpsc;
use std::time::{Duration, Instant};

const KEY: &str = "sk-test-0123456789-secret";

/// What the server does with its one request.
enum Reply {
    /// Answer with this HTTP status and body.
    Answer(u16, String),
    /// Read the request, then say nothing for this long.
    Silence(Duration),
}

/// A server on a free local port that handles one request; its URL, and
/// the request it got (headers and body) once it has.
fn serve(reply: Reply) -> (String, mpsc::Receiver<String>) {
    let listener = TcpListener::bind("127.0.0.1:0").expect("bind a local port");
    let url = format!(
        "http://{}/v1",
        listener.local_addr().expect("local address")
    );
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let Ok((stream, _)) = listener.accept() else {
            return;
        };
        let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
        let mut reader = BufReader::new(stream);
        let mut head = String::new();
        let mut length = 0usize;
        loop {
            let mut line = String::new();
            if reader.read_line(&mut line).unwrap_or(0) == 0 || line == "\r\n" {
                break;
            }
            if let Some(v) = line.to_ascii_lowercase().strip_prefix("content-length:") {
                length = v.trim().parse().unwrap_or(0);
            }
            head.push_str(&line);
        }
        let mut body = vec![0; length];
        let _ = reader.read_exact(&mut body);
        let _ = tx.send(format!("{head}\r\n{}", String::from_utf8_lossy(&body)));
        let mut stream = reader.into_inner();
        match reply {
            Reply::Answer(status, body) => {
                let _ = write!(
                    stream,
                    "HTTP/1.1 {status} X\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                    body.len()
                );
            }
            Reply::Silence(d) => std::thread::sleep(d),
        }
    });
    (url, rx)
}

/// A chat completion whose message calls `tool` with `arguments` (a JSON
/// object, sent as a string as OpenAI does).
fn tool_call(tool: &str, arguments: serde_json::Value) -> String {
    serde_json::json!({
        "id": "chatcmpl-1",
        "object": "chat.completion",
        "choices": [{
            "index": 0,
            "finish_reason": "tool_calls",
            "message": {
                "role": "assistant",
                "content": null,
                "tool_calls": [{
                    "id": "call_1",
                    "type": "function",
                    "function": { "name": tool, "arguments": arguments.to_string() }
                }]
            }
        }]
    })
    .to_string()
}

fn catalogue() -> Catalogue {
    Catalogue::new(
        ["coke", "mtn-dew", "sprite", "water", "beer"]
            .map(String::from)
            .to_vec(),
        vec![
            ContainerInfo::cylinder("cup", 352.9),
            ContainerInfo::cylinder("bowl", 670.0),
        ],
        ControllerLimits::default(),
    )
    .expect("catalogue")
}

/// `reply` from the server to "words"; the interpretation, the request
/// the server saw, and the time it took.
fn ask(reply: Reply, timeout_s: f64) -> (Interpretation, String, Duration) {
    let (url, seen) = serve(reply);
    let config =
        LlmConfig::new(&url, "test-model", Some(ApiKey::new(KEY)), timeout_s).expect("config");
    let defaults = Defaults {
        drink: None,
        container: "cup".into(),
    };
    let started = Instant::now();
    let got =
        LlmInterpreter::new(config).interpret("half a glass of coke", &catalogue(), &defaults);
    let took = started.elapsed();
    let request = seen
        .recv_timeout(Duration::from_secs(5))
        .unwrap_or_default();
    (got, request, took)
}

/// The refusal's line: it must be there, and never carry the key.
fn refusal(got: &Interpretation) -> String {
    let Interpretation::Refuse(r) = got else {
        panic!("expected a refusal, got {got:?}");
    };
    let line = r.to_string();
    assert!(!line.contains(KEY), "the key leaked: {line}");
    assert!(!format!("{got:?}").contains(KEY), "the key leaked: {got:?}");
    line
}

#[test]
fn llm_pour_tool_call_works() {
    let args =
        serde_json::json!({ "drink": "Coca-Cola", "container": "cup", "target_level_pct": 50 });
    let (got, request, _) = ask(Reply::Answer(200, tool_call("pour", args)), 5.0);
    let Interpretation::Pour(p) = &got else {
        panic!("expected a pour, got {got:?}");
    };
    assert_eq!((p.drink.as_str(), p.container.as_str()), ("coke", "cup"));
    assert_eq!(p.target_level_pct, 50.0);
    // The request: the endpoint, the key in its header, both tools, the model.
    assert!(
        request.starts_with("POST /v1/chat/completions"),
        "{request}"
    );
    assert!(request.contains(&format!("Bearer {KEY}")), "{request}");
    let body: serde_json::Value =
        serde_json::from_str(request.split("\r\n\r\n").nth(1).unwrap_or("")).expect("a JSON body");
    assert_eq!(body["model"], "test-model");
    let tools: Vec<&str> = body["tools"]
        .as_array()
        .expect("tools")
        .iter()
        .filter_map(|t| t["function"]["name"].as_str())
        .collect();
    assert_eq!(tools, ["pour", "ask_user"]);
}

#[test]
fn llm_pour_volume_works() {
    let args = serde_json::json!({ "drink": "water", "volume_ml": 200 });
    let (got, _, _) = ask(Reply::Answer(200, tool_call("pour", args)), 5.0);
    let Interpretation::Pour(p) = &got else {
        panic!("expected a pour, got {got:?}");
    };
    assert!((p.target_level_pct - 56.7).abs() < 0.1, "{p:?}");
}

#[test]
fn llm_ask_user_works() {
    let args = serde_json::json!({ "question": "Which drink: coke or water?" });
    let (got, _, _) = ask(Reply::Answer(200, tool_call("ask_user", args)), 5.0);
    let Interpretation::Ask(q) = &got else {
        panic!("expected a question, got {got:?}");
    };
    assert_eq!(q.text, "Which drink: coke or water?");
}

#[test]
fn llm_malformed_json_fails() {
    let (got, _, _) = ask(
        Reply::Answer(200, "{\"choices\": [ {\"message\": ".into()),
        5.0,
    );
    let line = refusal(&got);
    assert!(line.contains("not a chat completion"), "{line}");
}

#[test]
fn llm_malformed_arguments_fails() {
    let body = tool_call("pour", serde_json::json!({})).replace("{}", "{drink: coke");
    let (got, _, _) = ask(Reply::Answer(200, body), 5.0);
    let line = refusal(&got);
    assert!(line.contains("arguments are not valid"), "{line}");
}

#[test]
fn llm_text_refusal_fails() {
    let body = serde_json::json!({
        "choices": [{ "message": { "role": "assistant", "content": "I cannot help with pouring drinks." } }]
    })
    .to_string();
    let (got, _, _) = ask(Reply::Answer(200, body), 5.0);
    let line = refusal(&got);
    assert!(
        line.contains("called neither pour nor ask_user") && line.contains("I cannot help"),
        "{line}"
    );
}

#[test]
fn llm_timeout_fails() {
    let (got, _, took) = ask(Reply::Silence(Duration::from_secs(4)), 0.5);
    let line = refusal(&got);
    assert!(line.contains("no answer within 0.5 s"), "{line}");
    assert!(took < Duration::from_secs(3), "took {took:?}");
}

#[test]
fn llm_target_150_pct_fails() {
    let args = serde_json::json!({ "drink": "coke", "container": "cup", "target_level_pct": 150 });
    let (got, _, _) = ask(Reply::Answer(200, tool_call("pour", args)), 5.0);
    let line = refusal(&got);
    assert!(
        line.contains("more than the cup holds") && line.contains("91 %"),
        "{line}"
    );
}

#[test]
fn llm_target_95_pct_cut_to_capacity_works() {
    let args = serde_json::json!({ "drink": "coke", "target_level_pct": 95 });
    let (got, _, _) = ask(Reply::Answer(200, tool_call("pour", args)), 5.0);
    let Interpretation::Pour(p) = &got else {
        panic!("expected a pour, got {got:?}");
    };
    assert_eq!(p.target_level_pct, 91.0, "{p:?}");
}

#[test]
fn llm_negative_and_both_amounts_fail() {
    for (args, part) in [
        (
            serde_json::json!({ "drink": "coke", "volume_ml": -20 }),
            "negative",
        ),
        (
            serde_json::json!({ "drink": "coke", "volume_ml": 100, "target_level_pct": 30 }),
            "two amounts",
        ),
        (
            serde_json::json!({ "drink": "milk", "target_level_pct": 30 }),
            "there is no milk",
        ),
    ] {
        let (got, _, _) = ask(Reply::Answer(200, tool_call("pour", args)), 5.0);
        let line = refusal(&got);
        assert!(line.contains(part), "{line}");
    }
}

#[test]
fn llm_unknown_tool_fails() {
    let (got, _, _) = ask(
        Reply::Answer(200, tool_call("launch_rocket", serde_json::json!({}))),
        5.0,
    );
    assert!(refusal(&got).contains("unknown tool"));
}

/// A server that echoes the Authorization header in its error body: the
/// message names the status, not the key.
#[test]
fn llm_http_error_hides_key_fails() {
    let body = format!("{{\"error\": \"invalid key Bearer {KEY}\"}}");
    let (got, _, _) = ask(Reply::Answer(401, body), 5.0);
    let line = refusal(&got);
    assert!(
        line.contains("HTTP 401") && line.contains("[redacted]"),
        "{line}"
    );
}

#[test]
fn llm_unreachable_fails() {
    // A port that was free a moment ago: nothing listens there now.
    let port = TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let config = LlmConfig::new(
        &format!("http://127.0.0.1:{port}/v1"),
        "m",
        Some(ApiKey::new(KEY)),
        2.0,
    )
    .expect("config");
    let defaults = Defaults {
        drink: None,
        container: "cup".into(),
    };
    let got = LlmInterpreter::new(config).interpret("coke", &catalogue(), &defaults);
    assert!(refusal(&got).contains("cannot reach"));
}

#[test]
fn llm_config_debug_hides_key_works() {
    let config =
        LlmConfig::new("http://127.0.0.1:1/v1", "m", Some(ApiKey::new(KEY)), 20.0).expect("config");
    let shown = format!("{config:?}");
    assert!(
        !shown.contains(KEY) && shown.contains("[redacted]"),
        "{shown}"
    );
    assert!(LlmConfig::new("ftp://x", "m", None, 20.0).is_err());
    assert!(LlmConfig::new("http://x", "m", None, 0.0).is_err());
}
