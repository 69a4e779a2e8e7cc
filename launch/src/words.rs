//! Requests in words: `pour "half a glass of coke"`. A deterministic
//! parser, no network: the words become a pour request, one clarifying
//! question, or a refusal that says why (and, for too much, the most the
//! container takes).
//!
//! Levels are % of the container's inner height, as the camera sees them
//! and the controller pours to ("half a glass" is half its height).
//! Volumes become levels through the container's volume curve from the
//! cell's catalogue (`catalogue`); the controller's limits cut or refuse
//! what it would not pour. The optional LLM interpreter (`crate::llm`)
//! ends in the same `resolve`, so its answers are held to the same rules.

pub mod catalogue;
mod lexicon;
mod numbers;
mod parse;

pub use catalogue::{Catalogue, CatalogueError, ContainerInfo, ControllerLimits};
pub use parse::{parse, Amount, DrinkSaid, Said, Unit};

use catalogue::or_list;
use serde::Serialize;

/// "a little": the paper's smallest target, 30 % of the height (the
/// initial pour to 55 degrees alone delivers about 100 ml, so less is not
/// poured reliably).
pub const LITTLE_LEVEL_PCT: f64 = 30.0;

/// A volume whose level is under this, % of the height, is nothing to pour
/// (about 1 ml in the cup, within perception's noise of an empty glass).
pub const LEAST_LEVEL_PCT: f64 = 0.5;

/// What the words come to.
#[derive(Debug, Clone, PartialEq)]
pub enum Interpretation {
    /// A request the cell can pour.
    Pour(PourWords),
    /// One clarifying question; the answer completes `Question::said`.
    Ask(Question),
    /// Why nothing will be poured.
    Refuse(Refusal),
}

/// A pour the words asked for, within the controller's limits.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PourWords {
    /// pour-sim's name of the drink.
    pub drink: String,
    pub container: String,
    /// % of the container's height, in (0, the capacity limit].
    pub target_level_pct: f64,
    /// The volume at that level by the container's curve (an empty
    /// container), ml.
    pub expected_volume_ml: f64,
    /// The words that said the amount.
    pub amount_words: String,
    /// How the amount was read, when it was not said as a level.
    pub note: Option<String>,
}

/// A clarifying question, and what was understood so far.
#[derive(Debug, Clone, PartialEq)]
pub struct Question {
    pub text: String,
    pub said: Said,
}

/// Why a request is not poured: one line for the operator.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Refusal {
    /// Nothing but spaces or punctuation.
    #[error("nothing was asked: say a drink and an amount, e.g. \"half a glass of coke\"")]
    Empty,
    /// More than a sentence.
    #[error("the request is longer than {max_chars} characters")]
    TooLong { max_chars: usize },
    /// No drink, amount or container in it.
    #[error("could not make out a drink or an amount in \"{text}\" (try \"half a glass of coke\", \"200 ml of water\" or \"fill it to 70 percent\")")]
    Nonsense { text: String },
    /// The words say not to pour.
    #[error("\"{words}\": not pouring")]
    Negated { words: String },
    /// A negative amount.
    #[error("\"{words}\" is a negative amount: nothing can be poured back")]
    Negative { words: String },
    /// A zero amount.
    #[error("\"{words}\" is nothing to pour")]
    Zero { words: String },
    /// A number too large to be one.
    #[error("\"{words}\" is not a number that can be poured")]
    NotANumber { words: String },
    /// A weight, length, angle or time where a volume or level belongs.
    #[error("\"{words}\" is {measures}, not a volume or a level: say ml, fl oz, cups or percent")]
    NotAVolume {
        words: String,
        measures: &'static str,
    },
    /// A number with a word that is no unit.
    #[error("\"{words}\": not a unit the cell knows; say ml, l, fl oz, cups or percent")]
    UnknownUnit { words: String },
    /// Two amounts for one pour.
    #[error("two amounts for one pour (\"{first}\" and \"{second}\"): say one")]
    TwoAmounts { first: String, second: String },
    /// Several glasses asked for.
    #[error("\"{words}\": one glass at a time")]
    SeveralGlasses { words: String },
    /// A drink the cell has no can of.
    #[error("there is no {said} here; the cans are {known}")]
    UnknownDrink { said: String, known: String },
    /// A container the cell does not know.
    #[error("there is no {said} here; the containers are {known}")]
    UnknownContainer { said: String, known: String },
    /// More than the container holds.
    #[error("{asked} is more than the {container} holds ({rim_ml:.0} ml at the rim); the most it takes is {most_ml:.0} ml, {most_pct:.0} % of its height (the controller stops below the rim)")]
    TooMuch {
        asked: String,
        container: String,
        rim_ml: f64,
        most_ml: f64,
        most_pct: f64,
    },
    /// More than one can holds.
    #[error("{asked} is more than one can holds ({can_ml:.0} ml); the most is the whole can, about {most_pct:.0} % of the {container}")]
    MoreThanCan {
        asked: String,
        container: String,
        can_ml: f64,
        most_pct: f64,
    },
    /// The interpreter (the LLM) failed or answered nothing usable.
    #[error("{message}")]
    Interpreter { message: String },
}

/// What the words leave to the cell: the drink when none is named (`None`:
/// ask), and the container (the one under the can).
#[derive(Debug, Clone, PartialEq)]
pub struct Defaults {
    pub drink: Option<String>,
    pub container: String,
}

/// The words of `text` against the cell's catalogue.
pub fn interpret(text: &str, catalogue: &Catalogue, defaults: &Defaults) -> Interpretation {
    match parse(text) {
        Ok(said) => resolve(&said, catalogue, defaults),
        Err(refusal) => Interpretation::Refuse(refusal),
    }
}

/// A reply to `question`: the new words complete what it asked about.
pub fn interpret_reply(
    text: &str,
    question: &Question,
    catalogue: &Catalogue,
    defaults: &Defaults,
) -> Interpretation {
    match parse(text) {
        Ok(said) => resolve(&said.completing(&question.said), catalogue, defaults),
        Err(refusal) => Interpretation::Refuse(refusal),
    }
}

/// What was said, checked against the catalogue and the controller's
/// limits: refusals first (nothing else matters then), then at most one
/// question, else the pour.
pub fn resolve(said: &Said, catalogue: &Catalogue, defaults: &Defaults) -> Interpretation {
    match resolve_inner(said, catalogue, defaults) {
        Ok(pour) => Interpretation::Pour(pour),
        Err(Stop::Ask(text)) => Interpretation::Ask(Question {
            text,
            said: said.clone(),
        }),
        Err(Stop::Refuse(r)) => Interpretation::Refuse(r),
    }
}

enum Stop {
    Ask(String),
    Refuse(Refusal),
}

impl From<Refusal> for Stop {
    fn from(r: Refusal) -> Self {
        Stop::Refuse(r)
    }
}

fn resolve_inner(
    said: &Said,
    catalogue: &Catalogue,
    defaults: &Defaults,
) -> Result<PourWords, Stop> {
    let unknown_drink = |said: &str| Refusal::UnknownDrink {
        said: said.to_string(),
        known: catalogue.drink_list(),
    };
    match &said.drink {
        DrinkSaid::Unstocked(w) => return Err(unknown_drink(w).into()),
        DrinkSaid::Named { name, words } if !catalogue.has_drink(name) => {
            return Err(unknown_drink(words).into())
        }
        _ => {}
    }
    if said.containers_named.len() > 1 {
        let names: Vec<String> = said
            .containers_named
            .iter()
            .map(|c| format!("the {c}"))
            .collect();
        return Err(Stop::Ask(format!("Into {}?", or_list(&names))));
    }
    let container_name = said.container.as_deref().unwrap_or(&defaults.container);
    let container =
        catalogue
            .container(container_name)
            .ok_or_else(|| Refusal::UnknownContainer {
                said: container_name.to_string(),
                known: catalogue.container_list(),
            })?;
    let limits = catalogue.limits;
    let most_pct = limits.most_level_pct();
    let can_ml = limits.can_fill_ml;
    let too_much = |asked: String| Refusal::TooMuch {
        asked,
        container: container.name.clone(),
        rim_ml: container.capacity_ml,
        most_ml: container.volume_ml_at(most_pct).min(can_ml),
        most_pct: most_pct.min(container.level_pct_at(can_ml)),
    };
    let more_than_can = |asked: String| Refusal::MoreThanCan {
        asked,
        container: container.name.clone(),
        can_ml,
        most_pct: container.level_pct_at(can_ml).min(most_pct),
    };
    let words = said.amount_words.clone();
    let quoted = format!("\"{words}\"");
    // A volume's level, refused above the rim or above one can.
    let level_of_volume = |volume_ml: f64, note: &mut Option<String>| {
        if volume_ml > container.capacity_ml {
            return Err(too_much(quoted.clone()));
        }
        if volume_ml > can_ml + 0.5 {
            return Err(more_than_can(quoted.clone()));
        }
        let level = container.level_pct_at(volume_ml);
        // A sliver of a ml ("a third of .5 ml") is no level to pour to.
        if level < LEAST_LEVEL_PCT {
            return Err(Refusal::Zero {
                words: words.clone(),
            });
        }
        *note = Some(format!(
            "{volume_ml:.0} ml is {level:.1} % of the {}'s height (its volume curve, from empty)",
            container.name
        ));
        Ok(level)
    };
    // The level asked for, and how it was read.
    let mut note: Option<String> = None;
    let level_pct = match &said.amount {
        Some(Amount::LevelPct(p)) => {
            if *p > 100.0 {
                return Err(too_much(quoted).into());
            }
            Some(*p)
        }
        Some(Amount::VolumeMl(v)) => Some(level_of_volume(*v, &mut note)?),
        Some(Amount::Cans(k)) => Some(level_of_volume(k * can_ml, &mut note)?),
        Some(Amount::Fill) => {
            let can_pct = container.level_pct_at(can_ml);
            if can_pct < most_pct && container.volume_ml_at(most_pct) > can_ml {
                note = Some(format!(
                    "full: one can ({can_ml:.0} ml) fills the {} to about {can_pct:.0} %",
                    container.name
                ));
                Some(can_pct)
            } else {
                note = Some(format!(
                    "full: to the controller's capacity limit, {most_pct:.0} % of the height (the pre-pour check sees what is in it already)"
                ));
                Some(most_pct)
            }
        }
        Some(Amount::Little) => {
            let level = LITTLE_LEVEL_PCT.min(most_pct);
            note = Some(format!(
                "a little: {level:.0} % of the {} (about {:.0} ml), the least this cell pours reliably",
                container.name,
                container.volume_ml_at(level)
            ));
            Some(level)
        }
        _ => None,
    };
    let level_pct = match level_pct {
        Some(l) if l > most_pct => {
            note = Some(format!(
                "{quoted} cut to {most_pct:.0} %: the controller's capacity limit below the rim"
            ));
            Some(most_pct)
        }
        other => other,
    };
    // Whatever the amount was, the can must hold it (checked after the cut:
    // a wide bowl's 91 % is more than a can).
    if let Some(l) = level_pct {
        if container.volume_ml_at(l) > can_ml + 0.5 {
            return Err(more_than_can(quoted).into());
        }
    }

    let drink = match &said.drink {
        DrinkSaid::Named { name, .. } => name.clone(),
        DrinkSaid::OneOf { words, names } => {
            return Err(Stop::Ask(format!("Which {words}: {}?", or_list(names))));
        }
        DrinkSaid::None | DrinkSaid::Any | DrinkSaid::Unstocked(_) => match &defaults.drink {
            Some(d) if catalogue.has_drink(d) => d.clone(),
            Some(d) => return Err(unknown_drink(d).into()),
            None => {
                return Err(Stop::Ask(format!(
                    "Which drink: {}?",
                    catalogue.drink_list()
                )))
            }
        },
    };
    let Some(level_pct) = level_pct else {
        return Err(Stop::Ask(match &said.amount {
            Some(Amount::Bare(n)) => format!(
                "{n} what: percent of the {}'s height, or ml?",
                container.name
            ),
            Some(Amount::UnitOnly(Unit::Percent)) => "How many percent of its height?".to_string(),
            Some(Amount::UnitOnly(Unit::Volume(_))) => format!("How many {words}?"),
            _ => format!("How much {drink}? For example half a glass, 200 ml or 70 percent."),
        }));
    };
    let level_pct = (level_pct * 10.0).round() / 10.0;
    Ok(PourWords {
        drink,
        container: container.name.clone(),
        target_level_pct: level_pct,
        expected_volume_ml: (container.volume_ml_at(level_pct) * 10.0).round() / 10.0,
        amount_words: words,
        note,
    })
}

/// The interpretation as the `--json` object's `interpretation` field.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct InterpretationReport {
    /// `pour`, `ask` or `refuse`.
    pub kind: &'static str,
    /// `words` (the parser) or `llm`.
    pub interpreter: &'static str,
    #[serde(flatten)]
    pub pour: Option<PourWords>,
    pub question: Option<String>,
    pub refusal: Option<String>,
}

impl Interpretation {
    pub fn report(&self, interpreter: &'static str) -> InterpretationReport {
        let (kind, pour, question, refusal) = match self {
            Interpretation::Pour(p) => ("pour", Some(p.clone()), None, None),
            Interpretation::Ask(q) => ("ask", None, Some(q.text.clone()), None),
            Interpretation::Refuse(r) => ("refuse", None, None, Some(r.to_string())),
        };
        InterpretationReport {
            kind,
            interpreter,
            pour,
            question,
            refusal,
        }
    }
}
