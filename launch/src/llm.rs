//! The optional LLM interpreter: any OpenAI-compatible chat-completions
//! endpoint (llama.cpp's and Ollama's servers speak the same), with two
//! tools, `pour` and `ask_user`. Its answer goes through the same
//! `words::resolve` as typed words, so it can never ask for more than the
//! controller allows; whatever goes wrong ends in a refusal, never a pour.
//!
//! Configuration: `POUR_LLM_BASE_URL` (e.g. `http://localhost:8080/v1`),
//! `POUR_LLM_MODEL`, `POUR_LLM_API_KEY` (optional), `POUR_LLM_TIMEOUT_S`
//! (default 20), each over the same keys (`base_url`, `model`, `api_key`,
//! `timeout_s`) of a JSON file: `POUR_LLM_CONFIG`, else
//! `$XDG_CONFIG_HOME/pour/llm.json` or `~/.config/pour/llm.json`. The key
//! is sent in the Authorization header only: never logged or printed, and
//! taken out of every error message.

use crate::words::{
    self, Amount, Catalogue, Defaults, DrinkSaid, Interpretation, Question, Refusal, Said,
};
use serde::Deserialize;
use serde_json::{json, Value};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// How long one answer may take by default, s: a small local model
/// answers a one-sentence request in a few seconds on a CPU.
pub const DEFAULT_TIMEOUT_S: f64 = 20.0;
/// The longest answer read, bytes.
const MAX_ANSWER_BYTES: u64 = 1 << 20;
/// How much of a model's text a refusal quotes, characters.
const QUOTED_CHARS: usize = 160;

/// The API key: shown as `[redacted]` by `Debug`, so no log of the config
/// can carry it.
#[derive(Clone, PartialEq, Eq)]
pub struct ApiKey(String);

impl ApiKey {
    pub fn new(key: &str) -> Self {
        ApiKey(key.to_string())
    }
}

impl std::fmt::Debug for ApiKey {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("[redacted]")
    }
}

/// Where the model is and how long to wait for it.
#[derive(Debug, Clone, PartialEq)]
pub struct LlmConfig {
    /// Up to and including `/v1`; `/chat/completions` is added.
    pub base_url: String,
    pub model: String,
    pub api_key: Option<ApiKey>,
    pub timeout: Duration,
}

/// Why the interpreter gave no pour and no question.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LlmError {
    /// A setting is missing or wrong.
    #[error("LLM config: {key}: {why}")]
    Config { key: &'static str, why: String },
    /// No answer within the time-out.
    #[error("the LLM at {base_url} gave no answer within {seconds} s")]
    Timeout { base_url: String, seconds: f64 },
    /// The server could not be reached.
    #[error("cannot reach the LLM at {base_url}: {reason}")]
    Unreachable { base_url: String, reason: String },
    /// The server answered with an HTTP error.
    #[error("the LLM at {base_url} answered HTTP {status}: {body}")]
    Status {
        base_url: String,
        status: u16,
        body: String,
    },
    /// The answer is not the JSON of a chat completion.
    #[error("the LLM's answer is not a chat completion: {detail}")]
    Malformed { detail: String },
    /// Text, no tool call: the model declined or chatted.
    #[error("the LLM called neither pour nor ask_user; it said: \"{text}\"")]
    NoToolCall { text: String },
    /// A tool this client does not offer.
    #[error("the LLM called an unknown tool '{name}'")]
    UnknownTool { name: String },
    /// The tool's arguments are not what its schema says.
    #[error("the LLM's {tool} arguments are not valid: {detail}")]
    BadArguments { tool: &'static str, detail: String },
}

#[derive(Debug, Default, Deserialize)]
struct ConfigFile {
    base_url: Option<String>,
    model: Option<String>,
    api_key: Option<String>,
    timeout_s: Option<f64>,
}

impl LlmConfig {
    /// The configuration from the environment over the config file;
    /// `Ok(None)` when no base URL is set anywhere (no LLM configured).
    pub fn from_env() -> Result<Option<Self>, LlmError> {
        let env = |k: &str| std::env::var(k).ok().filter(|v| !v.trim().is_empty());
        let file_path = env("POUR_LLM_CONFIG")
            .map(PathBuf::from)
            .or_else(default_config_path);
        let file = match &file_path {
            Some(path) if path.is_file() || env("POUR_LLM_CONFIG").is_some() => {
                read_config_file(path)?
            }
            _ => ConfigFile::default(),
        };
        let Some(base_url) = env("POUR_LLM_BASE_URL").or(file.base_url) else {
            return Ok(None);
        };
        let model = env("POUR_LLM_MODEL")
            .or(file.model)
            .ok_or(LlmError::Config {
                key: "POUR_LLM_MODEL",
                why: "not set (the model's name on the server)".to_string(),
            })?;
        let timeout_s = match env("POUR_LLM_TIMEOUT_S") {
            Some(text) => text.trim().parse::<f64>().map_err(|_| LlmError::Config {
                key: "POUR_LLM_TIMEOUT_S",
                why: format!("'{text}' is not a number of seconds"),
            })?,
            None => file.timeout_s.unwrap_or(DEFAULT_TIMEOUT_S),
        };
        let api_key = env("POUR_LLM_API_KEY")
            .or(file.api_key)
            .map(|k| ApiKey::new(&k));
        LlmConfig::new(&base_url, &model, api_key, timeout_s).map(Some)
    }

    /// A configuration, checked: an http(s) URL, a model name, a time-out
    /// of 0.1-300 s.
    pub fn new(
        base_url: &str,
        model: &str,
        api_key: Option<ApiKey>,
        timeout_s: f64,
    ) -> Result<Self, LlmError> {
        let base_url = base_url.trim().trim_end_matches('/').to_string();
        if !(base_url.starts_with("http://") || base_url.starts_with("https://")) {
            return Err(LlmError::Config {
                key: "POUR_LLM_BASE_URL",
                why: format!("'{base_url}' is not an http:// or https:// URL"),
            });
        }
        if model.trim().is_empty() {
            return Err(LlmError::Config {
                key: "POUR_LLM_MODEL",
                why: "empty".to_string(),
            });
        }
        if !(timeout_s.is_finite() && (0.1..=300.0).contains(&timeout_s)) {
            return Err(LlmError::Config {
                key: "POUR_LLM_TIMEOUT_S",
                why: format!("{timeout_s} is outside 0.1-300 s"),
            });
        }
        Ok(LlmConfig {
            base_url,
            model: model.trim().to_string(),
            api_key,
            timeout: Duration::from_secs_f64(timeout_s),
        })
    }
}

fn default_config_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| Path::new(&h).join(".config")))?;
    Some(base.join("pour").join("llm.json"))
}

fn read_config_file(path: &Path) -> Result<ConfigFile, LlmError> {
    let bad = |why: String| LlmError::Config {
        key: "POUR_LLM_CONFIG",
        why: format!("{}: {why}", path.display()),
    };
    let text = std::fs::read_to_string(path).map_err(|e| bad(e.to_string()))?;
    // serde_json's message names the line and column, never the value.
    serde_json::from_str(&text).map_err(|e| bad(e.to_string()))
}

/// One conversation with the model: the messages so far, so that a reply
/// to its question is read in context.
#[derive(Debug)]
pub struct LlmInterpreter {
    config: LlmConfig,
    agent: ureq::Agent,
    messages: Vec<Value>,
}

impl LlmInterpreter {
    pub fn new(config: LlmConfig) -> Self {
        let agent = ureq::AgentBuilder::new().timeout(config.timeout).build();
        LlmInterpreter {
            config,
            agent,
            messages: Vec::new(),
        }
    }

    /// The operator's words, read by the model, checked as typed words are.
    /// Every failure is a refusal naming what went wrong, without the key.
    pub fn interpret(
        &mut self,
        text: &str,
        catalogue: &Catalogue,
        defaults: &Defaults,
    ) -> Interpretation {
        if self.messages.is_empty() {
            self.messages
                .push(json!({ "role": "system", "content": system_prompt(catalogue, defaults) }));
        }
        self.messages
            .push(json!({ "role": "user", "content": text }));
        let answer = self.ask().and_then(|body| tool_call(&body));
        let interpretation = match answer {
            Ok(ToolCall::Pour(said)) => words::resolve(&said, catalogue, defaults),
            Ok(ToolCall::AskUser(question)) => {
                self.messages
                    .push(json!({ "role": "assistant", "content": question }));
                Interpretation::Ask(Question {
                    text: question,
                    said: Said::default(),
                })
            }
            Ok(ToolCall::Refused(r)) => Interpretation::Refuse(r),
            Err(e) => Interpretation::Refuse(Refusal::Interpreter {
                message: self.redact(&e.to_string()),
            }),
        };
        if !matches!(interpretation, Interpretation::Ask(_)) {
            // A new request starts a new conversation.
            self.messages.truncate(1);
        }
        interpretation
    }

    /// Sends the conversation; the answer's body.
    fn ask(&self) -> Result<String, LlmError> {
        let url = format!("{}/chat/completions", self.config.base_url);
        let body = json!({
            "model": self.config.model,
            "messages": self.messages,
            "tools": tools(),
            "tool_choice": "auto",
            "temperature": 0,
        });
        let mut request = self
            .agent
            .post(&url)
            .set("Content-Type", "application/json");
        if let Some(ApiKey(key)) = &self.config.api_key {
            request = request.set("Authorization", &format!("Bearer {key}"));
        }
        let started = Instant::now();
        let base_url = self.config.base_url.clone();
        let timed_out =
            |started: Instant| started.elapsed() + Duration::from_millis(50) >= self.config.timeout;
        match request.send_string(&body.to_string()) {
            Ok(response) => read_body(response).map_err(|e| {
                if timed_out(started) {
                    LlmError::Timeout {
                        base_url: base_url.clone(),
                        seconds: self.config.timeout.as_secs_f64(),
                    }
                } else {
                    LlmError::Malformed { detail: e }
                }
            }),
            Err(ureq::Error::Status(status, response)) => {
                let text = read_body(response).unwrap_or_default();
                Err(LlmError::Status {
                    base_url,
                    status,
                    body: text.chars().take(QUOTED_CHARS).collect(),
                })
            }
            Err(ureq::Error::Transport(t)) => {
                if timed_out(started) {
                    Err(LlmError::Timeout {
                        base_url,
                        seconds: self.config.timeout.as_secs_f64(),
                    })
                } else {
                    Err(LlmError::Unreachable {
                        base_url,
                        reason: t.to_string(),
                    })
                }
            }
        }
    }

    /// `message` without the API key in it.
    fn redact(&self, message: &str) -> String {
        match &self.config.api_key {
            Some(ApiKey(key)) if !key.is_empty() => message.replace(key.as_str(), "[redacted]"),
            _ => message.to_string(),
        }
    }
}

fn read_body(response: ureq::Response) -> Result<String, String> {
    use std::io::Read;
    let mut text = String::new();
    response
        .into_reader()
        .take(MAX_ANSWER_BYTES)
        .read_to_string(&mut text)
        .map_err(|e| format!("reading the answer: {e}"))?;
    Ok(text)
}

/// What the model asked for.
#[derive(Debug, Clone, PartialEq)]
enum ToolCall {
    Pour(Said),
    AskUser(String),
    /// Arguments the typed words would refuse too (a negative volume).
    Refused(Refusal),
}

/// The first tool call of a chat completion's body.
fn tool_call(body: &str) -> Result<ToolCall, LlmError> {
    let malformed = |detail: String| LlmError::Malformed { detail };
    let value: Value =
        serde_json::from_str(body).map_err(|e| malformed(format!("not JSON ({e})")))?;
    let message = value
        .pointer("/choices/0/message")
        .ok_or_else(|| malformed("no choices[0].message".to_string()))?;
    let call = message.pointer("/tool_calls/0/function");
    let Some(call) = call else {
        let text = message
            .get("content")
            .and_then(Value::as_str)
            .unwrap_or("")
            .trim();
        return Err(LlmError::NoToolCall {
            text: text.chars().take(QUOTED_CHARS).collect(),
        });
    };
    let name = call.get("name").and_then(Value::as_str).unwrap_or("");
    // OpenAI sends the arguments as a JSON string; some servers as an object.
    let arguments: Value = match call.get("arguments") {
        Some(Value::String(text)) => {
            serde_json::from_str(text).map_err(|e| LlmError::BadArguments {
                tool: if name == "ask_user" {
                    "ask_user"
                } else {
                    "pour"
                },
                detail: format!("not JSON ({e})"),
            })?
        }
        Some(v @ Value::Object(_)) => v.clone(),
        _ => Value::Object(Default::default()),
    };
    match name {
        "pour" => pour_call(&arguments),
        "ask_user" => {
            let question = arguments
                .get("question")
                .and_then(Value::as_str)
                .map(str::trim)
                .filter(|q| !q.is_empty())
                .ok_or_else(|| LlmError::BadArguments {
                    tool: "ask_user",
                    detail: "no question".to_string(),
                })?;
            Ok(ToolCall::AskUser(
                question.chars().take(QUOTED_CHARS).collect(),
            ))
        }
        other => Err(LlmError::UnknownTool {
            name: other.chars().take(40).collect(),
        }),
    }
}

#[derive(Debug, Deserialize)]
struct PourArgs {
    drink: Option<String>,
    container: Option<String>,
    target_level_pct: Option<f64>,
    volume_ml: Option<f64>,
}

/// The pour tool's arguments as words would have said them.
fn pour_call(arguments: &Value) -> Result<ToolCall, LlmError> {
    let args: PourArgs =
        serde_json::from_value(arguments.clone()).map_err(|e| LlmError::BadArguments {
            tool: "pour",
            detail: e.to_string(),
        })?;
    let (amount, amount_words) = match (args.target_level_pct, args.volume_ml) {
        (Some(pct), Some(ml)) => {
            return Ok(ToolCall::Refused(Refusal::TwoAmounts {
                first: format!("{pct} %"),
                second: format!("{ml} ml"),
            }))
        }
        (Some(pct), None) => (Some(Amount::LevelPct(pct)), format!("{pct} %")),
        (None, Some(ml)) => (Some(Amount::VolumeMl(ml)), format!("{ml} ml")),
        (None, None) => (None, String::new()),
    };
    if let Some(Amount::LevelPct(v) | Amount::VolumeMl(v)) = &amount {
        if !v.is_finite() {
            return Ok(ToolCall::Refused(Refusal::NotANumber {
                words: amount_words,
            }));
        }
        if *v < 0.0 {
            return Ok(ToolCall::Refused(Refusal::Negative {
                words: amount_words,
            }));
        }
        if *v == 0.0 {
            return Ok(ToolCall::Refused(Refusal::Zero {
                words: amount_words,
            }));
        }
    }
    // Names through the same lexicon as typed words ("Coca-Cola", "the
    // measuring cup").
    let drink = match args
        .drink
        .as_deref()
        .map(str::trim)
        .filter(|d| !d.is_empty())
    {
        None => DrinkSaid::None,
        Some(d) => match words::parse(d).map(|s| s.drink) {
            Ok(DrinkSaid::None | DrinkSaid::Any) | Err(_) => {
                DrinkSaid::Unstocked(d.chars().take(40).collect())
            }
            Ok(said) => said,
        },
    };
    let container = args
        .container
        .as_deref()
        .map(str::trim)
        .filter(|c| !c.is_empty())
        .map(|c| {
            words::parse(c)
                .ok()
                .and_then(|s| s.container)
                .unwrap_or_else(|| c.chars().take(40).collect())
        });
    Ok(ToolCall::Pour(Said {
        drink,
        containers_named: container.iter().cloned().collect(),
        container,
        amount,
        amount_words,
        ignored: Vec::new(),
    }))
}

/// What the model is told about the cell.
fn system_prompt(catalogue: &Catalogue, defaults: &Defaults) -> String {
    let containers: Vec<String> = catalogue
        .containers
        .iter()
        .filter(|c| c.present)
        .map(|c| format!("{} ({:.0} ml at the rim)", c.name, c.capacity_ml))
        .collect();
    format!(
        "You turn a bartender robot operator's words into one pour. Drinks: {}. Containers: {}; \
         default container: {}{}. Levels are percent of the container's height; the robot pours \
         at most {:.0} % and one can holds {:.0} ml. Call the pour tool with the drink, the \
         container, and either target_level_pct or volume_ml (never both). If the request is \
         ambiguous, call ask_user with one short question. Never invent an amount.",
        catalogue.drinks.join(", "),
        containers.join(", "),
        defaults.container,
        defaults
            .drink
            .as_ref()
            .map_or(String::new(), |d| format!("; default drink: {d}")),
        catalogue.limits.most_level_pct(),
        catalogue.limits.can_fill_ml,
    )
}

/// The two tools, as JSON schemas.
fn tools() -> Value {
    json!([
        {
            "type": "function",
            "function": {
                "name": "pour",
                "description": "Pour one drink into one container, to a level or a volume.",
                "parameters": {
                    "type": "object",
                    "properties": {
                        "drink": { "type": "string" },
                        "container": { "type": "string" },
                        "target_level_pct": { "type": "number", "description": "percent of the container's height, 0-100" },
                        "volume_ml": { "type": "number", "description": "millilitres" }
                    },
                    "required": ["drink"]
                }
            }
        },
        {
            "type": "function",
            "function": {
                "name": "ask_user",
                "description": "Ask the operator one short clarifying question.",
                "parameters": {
                    "type": "object",
                    "properties": { "question": { "type": "string" } },
                    "required": ["question"]
                }
            }
        }
    ])
}
