//! `pour "half a glass of coke"`: words to a request, then the same pour
//! and the same report as `pour sim`, with the words and how they were
//! read added to the `--json` object. `pour` with no request keeps a
//! conversation: a question is answered, a pour whose pre-pour checks did
//! not pass can go again.

use crate::llm::LlmInterpreter;
use crate::report::Summary;
use crate::sim_pour::{self, SimPour};
use crate::words::{self, Catalogue, Defaults, Interpretation, InterpretationReport, Question};
use serde::Serialize;
use std::io::{BufRead, IsTerminal, Write};

/// Which interpreter reads the words.
#[derive(Debug)]
pub enum Interpreter {
    /// The deterministic parser (`crate::words`).
    Words,
    /// An OpenAI-compatible endpoint (`crate::llm`).
    Llm(Box<LlmInterpreter>),
}

impl Interpreter {
    fn name(&self) -> &'static str {
        match self {
            Interpreter::Words => "words",
            Interpreter::Llm(_) => "llm",
        }
    }

    /// `text`, or the reply to `pending` when a question is open.
    pub fn interpret(
        &mut self,
        text: &str,
        pending: Option<&Question>,
        catalogue: &Catalogue,
        defaults: &Defaults,
    ) -> Interpretation {
        match (self, pending) {
            (Interpreter::Words, Some(q)) => words::interpret_reply(text, q, catalogue, defaults),
            (Interpreter::Words, None) => words::interpret(text, catalogue, defaults),
            (Interpreter::Llm(llm), _) => llm.interpret(text, catalogue, defaults),
        }
    }
}

/// A pour's `--json` object with the words added (the fields of `pour
/// sim`'s object are all there, unchanged).
#[derive(Debug, Serialize)]
struct WithWords<'a, T: Serialize> {
    #[serde(flatten)]
    run: &'a T,
    request_text: &'a str,
    interpretation: InterpretationReport,
}

/// The `--json` object of words that were not poured: refused, or with a
/// question open. No pour ran.
#[derive(Debug, Serialize)]
struct NotPoured<'a> {
    drink: Option<String>,
    container: Option<String>,
    target_pct: Option<f64>,
    seed: u64,
    realtime: bool,
    /// `invalid_request` (refused) or `needs_clarification` (a question).
    outcome: &'static str,
    /// The one line the operator got.
    error: String,
    /// The clarifying question, when there is one.
    question: Option<String>,
    fault: &'static str,
    request_text: &'a str,
    interpretation: InterpretationReport,
}

/// How one request in words ended.
#[derive(Debug, Clone)]
pub enum Turn {
    /// The pour ran; `done` or not.
    Poured(Box<Poured>),
    /// The pour could not run (an unknown name, a cell that would not
    /// start).
    NotRun,
    /// A clarifying question is open.
    Asked(Question),
    /// Refused.
    Refused,
}

/// A pour that ran: the request, its report, how the words were read.
#[derive(Debug, Clone)]
pub struct Poured {
    pub done: bool,
    pub request: SimPour,
    pub summary: Summary,
    pub report: InterpretationReport,
}

/// One request: interpret `text`, pour or answer, print the report (one
/// JSON object with `json`).
pub fn request(
    text: &str,
    pending: Option<&Question>,
    interpreter: &mut Interpreter,
    catalogue: &Catalogue,
    defaults: &Defaults,
    cell: &SimPour,
    json: bool,
) -> Turn {
    let interpretation = interpreter.interpret(text, pending, catalogue, defaults);
    let report = interpretation.report(interpreter.name());
    match interpretation {
        Interpretation::Pour(pour) => {
            eprintln!(
                "pour: {} to {:.1} % of the {} (about {:.0} ml){}",
                pour.drink,
                pour.target_level_pct,
                pour.container,
                pour.expected_volume_ml,
                pour.note
                    .as_ref()
                    .map_or(String::new(), |n| format!("; {n}"))
            );
            let request = SimPour {
                drink: pour.drink.clone(),
                container: pour.container.clone(),
                target_pct: pour.target_level_pct,
                ..cell.clone()
            };
            run_pour(text, report, request, json)
        }
        Interpretation::Ask(question) => {
            if json {
                print_json(&NotPoured {
                    error: format!("the request needs an answer: {}", question.text),
                    question: Some(question.text.clone()),
                    outcome: "needs_clarification",
                    ..not_poured(text, report, cell)
                });
            } else {
                println!("{}", question.text);
            }
            Turn::Asked(question)
        }
        Interpretation::Refuse(refusal) => {
            let line = refusal.to_string();
            eprintln!("pour: {line}");
            if json {
                print_json(&NotPoured {
                    error: line,
                    ..not_poured(text, report, cell)
                });
            }
            Turn::Refused
        }
    }
}

fn not_poured<'a>(text: &'a str, report: InterpretationReport, cell: &SimPour) -> NotPoured<'a> {
    NotPoured {
        drink: report.pour.as_ref().map(|p| p.drink.clone()),
        container: report.pour.as_ref().map(|p| p.container.clone()),
        target_pct: report.pour.as_ref().map(|p| p.target_level_pct),
        seed: cell.seed,
        realtime: cell.realtime,
        outcome: "invalid_request",
        error: String::new(),
        question: None,
        fault: "none",
        request_text: text,
        interpretation: report,
    }
}

/// The pour itself, as `pour sim` runs and reports it.
fn run_pour(text: &str, report: InterpretationReport, request: SimPour, json: bool) -> Turn {
    match sim_pour::run(&request) {
        Ok(summary) => {
            if let Some(line) = summary.operator_line() {
                eprintln!("pour: {line}");
            }
            if json {
                print_json(&WithWords {
                    run: &summary,
                    request_text: text,
                    interpretation: report.clone(),
                });
            } else {
                println!("{}", summary.text());
            }
            Turn::Poured(Box::new(Poured {
                done: sim_pour::succeeded(&summary),
                request,
                summary,
                report,
            }))
        }
        Err(failure) => {
            let line = format!("{:#}", failure.error);
            eprintln!("pour: {line}");
            if json {
                let failed = failure.failed_run(&request, line);
                print_json(&WithWords {
                    run: &failed,
                    request_text: text,
                    interpretation: report,
                });
            }
            Turn::NotRun
        }
    }
}

/// Prints `value` as one JSON line, or one line on stderr why not.
fn print_json(value: &impl Serialize) {
    match serde_json::to_string(value) {
        Ok(text) => println!("{text}"),
        Err(e) => eprintln!("pour: cannot write JSON: {e}"),
    }
}

/// Words that end the conversation.
const QUIT: &[&str] = &[
    "quit",
    "exit",
    "bye",
    "q",
    "done",
    "no thanks",
    "nothing",
    "goodbye",
];
/// Words that pour the last request again (after its checks failed).
const AGAIN: &[&str] = &[
    "again",
    "retry",
    "try again",
    "yes",
    "ok",
    "okay",
    "go",
    "ready",
    "done placing",
];

/// The conversation: requests read line by line from `input` until quit
/// or the end of input. A question waits for its answer; a pour whose
/// pre-pour checks did not pass (no cup, an opaque one) is offered again.
pub fn converse(
    input: &mut dyn BufRead,
    interpreter: &mut Interpreter,
    catalogue: &Catalogue,
    defaults: &Defaults,
    cell: &SimPour,
    json: bool,
) {
    let terminal = std::io::stdin().is_terminal();
    let mut defaults = defaults.clone();
    let mut pending: Option<Question> = None;
    let mut retry: Option<Retry> = None;
    let say = |line: &str| {
        if !json {
            println!("{line}");
        }
    };
    say(
        "What shall I pour? (e.g. \"half a glass of coke\", \"200 ml of water\"; \"quit\" to stop)",
    );
    loop {
        if terminal {
            eprint!("> ");
            let _ = std::io::stderr().flush();
        }
        let mut line = String::new();
        match input.read_line(&mut line) {
            Ok(0) => break,
            Ok(_) => {}
            Err(e) => {
                eprintln!("pour: cannot read the request: {e}");
                break;
            }
        }
        let text = line.trim();
        let lower = text.to_lowercase();
        if text.is_empty() {
            continue;
        }
        if QUIT.contains(&lower.as_str()) {
            break;
        }
        if let (true, Some(again)) = (AGAIN.contains(&lower.as_str()), retry.take()) {
            let turn = run_pour(&again.text, again.report, again.request, json);
            retry = after_pour(&turn, &again.text, &say);
            continue;
        }
        let turn = request(
            text,
            pending.as_ref(),
            interpreter,
            catalogue,
            &defaults,
            cell,
            json,
        );
        pending = None;
        retry = None;
        match &turn {
            Turn::Asked(q) => pending = Some(q.clone()),
            Turn::Poured(poured) => {
                // "top it up" next means the same drink.
                defaults.drink = Some(poured.request.drink.clone());
                retry = after_pour(&turn, text, &say);
            }
            Turn::NotRun | Turn::Refused => say("Anything else?"),
        }
    }
}

/// A pour to run again once the operator has fixed what the pre-pour
/// checks asked for.
struct Retry {
    text: String,
    report: InterpretationReport,
    request: SimPour,
}

/// After a pour: offer it again when the pre-pour checks stopped it.
fn after_pour(turn: &Turn, text: &str, say: &dyn Fn(&str)) -> Option<Retry> {
    let Turn::Poured(poured) = turn else {
        return None;
    };
    let Poured {
        summary,
        request,
        report,
        ..
    } = poured.as_ref();
    let checks_failed = matches!(
        summary.outcome.as_str(),
        "no_container" | "opaque_container"
    );
    if checks_failed {
        say(if summary.outcome == "no_container" {
            "No cup was seen: please place a transparent cup under the can, then say \"again\" (or \"quit\")."
        } else {
            "That container is not transparent: please use a transparent cup, then say \"again\" (or \"quit\")."
        });
        Some(Retry {
            text: text.to_string(),
            report: report.clone(),
            request: request.clone(),
        })
    } else {
        say("Anything else?");
        None
    }
}
