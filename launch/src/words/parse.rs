//! From tokens to what was said: the drink, the container, the amount.
//! Nothing here knows the cell; `resolve` checks what was said against
//! its catalogue and limits.

use super::lexicon::{self, CAN_UNIT};
use super::numbers::{self, NumberKind, MAX_CHARS};
use super::Refusal;

/// The drink, as said.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum DrinkSaid {
    /// Nothing about the drink.
    #[default]
    None,
    /// "a drink", "something": a drink, none named.
    Any,
    /// One drink, by pour-sim's name, and the words that named it.
    Named { name: String, words: String },
    /// Words for several drinks ("soda"), or several drinks named.
    OneOf { words: String, names: Vec<String> },
    /// A drink the cell has no can of.
    Unstocked(String),
}

/// How much, as said.
#[derive(Debug, Clone, PartialEq)]
pub enum Amount {
    /// % of the container's height ("70 percent", "half a glass").
    LevelPct(f64),
    /// A volume ("200 ml", "1 cup").
    VolumeMl(f64),
    /// Cans ("a can", "2 cans"): the can's fill each.
    Cans(f64),
    /// "fill it", "top it up", "a glass of": to the capacity limit.
    Fill,
    /// "a little": the stated small amount.
    Little,
    /// A number without a unit ("pour 60").
    Bare(f64),
    /// A unit without a number ("ml", "percent"): the answer to "60 what?".
    UnitOnly(Unit),
    /// "some", "a lot": an amount, not said.
    Vague(String),
}

/// A unit said alone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Unit {
    Percent,
    /// ml per unit.
    Volume(f64),
}

/// What the words said, before the cell's catalogue is applied.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Said {
    pub drink: DrinkSaid,
    /// pour-sim's name of the container named; `None`: whatever is there.
    pub container: Option<String>,
    /// Two different containers were named.
    pub containers_named: Vec<String>,
    pub amount: Option<Amount>,
    /// The words that said the amount ("half a glass").
    pub amount_words: String,
    /// Words the parser did not use (shown, never guessed at).
    pub ignored: Vec<String>,
}

impl Said {
    /// What `self` (a reply) says, with what it leaves out taken from
    /// `earlier` (the request the question was about): "coke" answers
    /// "which drink?", "ml" answers "60 what?".
    pub fn completing(self, earlier: &Said) -> Said {
        // "60" then "ml", or "ml" then "200": the number and its unit.
        let (amount, amount_words) = match (&self.amount, &earlier.amount) {
            (Some(Amount::UnitOnly(unit)), Some(Amount::Bare(n))) => (
                Some(with_unit(*n, *unit)),
                format!("{} {}", earlier.amount_words, self.amount_words),
            ),
            (Some(Amount::Bare(n)), Some(Amount::UnitOnly(unit))) => (
                Some(with_unit(*n, *unit)),
                format!("{} {}", self.amount_words, earlier.amount_words),
            ),
            (None, a) => (a.clone(), earlier.amount_words.clone()),
            (a, _) => (a.clone(), self.amount_words.clone()),
        };
        Said {
            drink: match self.drink {
                DrinkSaid::None | DrinkSaid::Any => earlier.drink.clone(),
                d => d,
            },
            container: self.container.or_else(|| earlier.container.clone()),
            containers_named: if self.containers_named.is_empty() {
                earlier.containers_named.clone()
            } else {
                self.containers_named
            },
            amount,
            amount_words,
            ignored: self.ignored,
        }
    }
}

fn with_unit(n: f64, unit: Unit) -> Amount {
    match unit {
        Unit::Percent => Amount::LevelPct(n),
        Unit::Volume(CAN_UNIT) => Amount::Cans(n),
        Unit::Volume(ml) => Amount::VolumeMl(n * ml),
    }
}

/// What the text says; a refusal for what no cell could pour (nothing
/// said, a negative or zero amount, a weight, two amounts, a negation).
pub fn parse(text: &str) -> Result<Said, Refusal> {
    if text.chars().count() > MAX_CHARS {
        return Err(Refusal::TooLong {
            max_chars: MAX_CHARS,
        });
    }
    let tokens = numbers::tokens(text);
    if tokens.is_empty() {
        return Err(Refusal::Empty);
    }
    for at in 0..tokens.len() {
        if let Some(n) = lexicon::longest_phrase(lexicon::NEGATIONS, &tokens, at) {
            return Err(Refusal::Negated {
                words: tokens[at..at + n].join(" "),
            });
        }
    }
    let mut used = vec![false; tokens.len()];
    let mut amounts: Vec<(Amount, String)> = Vec::new();
    let mut drinks: Vec<(String, String)> = Vec::new();
    let mut families: Vec<(String, Vec<String>)> = Vec::new();
    let mut any_drink = false;
    let mut unstocked: Option<String> = None;
    let mut containers: Vec<String> = Vec::new();
    let mut fill = false;
    let mut little = false;
    let mut vague: Option<String> = None;
    let mut orphan_units: Vec<(Unit, String)> = Vec::new();

    // Numbers first: what follows a number says what it counts.
    let mut at = 0;
    while at < tokens.len() {
        let negative = tokens[at].starts_with('-')
            || (numbers::negative_word(&tokens[at])
                && numbers::number_at(&tokens, at + 1).is_some());
        let from = if numbers::negative_word(&tokens[at]) {
            at + 1
        } else {
            at
        };
        let Some(n) = numbers::number_at(&tokens, from) else {
            at += 1;
            continue;
        };
        let words_from = at;
        let mut end = from + n.len;
        if negative || n.value < 0.0 {
            return Err(Refusal::Negative {
                words: tokens[words_from..end].join(" "),
            });
        }
        if !n.value.is_finite() {
            return Err(Refusal::NotANumber {
                words: tokens[words_from..end].join(" "),
            });
        }
        let (amount, after) = amount_after(&tokens, end, n)?;
        end = after.end;
        if let Some(c) = after.container {
            containers.push(c);
        }
        let words = tokens[words_from..end].join(" ");
        if amount_is_zero(&amount) {
            return Err(Refusal::Zero { words });
        }
        amounts.push((amount, words));
        used[words_from..end].iter_mut().for_each(|u| *u = true);
        at = end;
    }

    // Then the phrases, longest first at each place.
    let mut at = 0;
    while at < tokens.len() {
        if used[at] {
            at += 1;
            continue;
        }
        let take = |len: usize, used: &mut Vec<bool>| {
            used[at..at + len].iter_mut().for_each(|u| *u = true);
            at + len
        };
        let said = |len: usize| tokens[at..at + len].join(" ");
        if let Some(len) = lexicon::longest_phrase(lexicon::WHOLE_CAN, &tokens, at) {
            amounts.push((Amount::Cans(1.0), said(len)));
            at = take(len, &mut used);
        } else if let Some((len, name)) = lexicon::longest(lexicon::DRINKS, &tokens, at) {
            drinks.push((name.to_string(), said(len)));
            at = take(len, &mut used);
        } else if let Some((len, names)) = lexicon::longest(lexicon::DRINK_FAMILIES, &tokens, at) {
            families.push((said(len), names.iter().map(|s| s.to_string()).collect()));
            at = take(len, &mut used);
        } else if let Some(len) = lexicon::longest_phrase(lexicon::FILL, &tokens, at) {
            fill = true;
            at = take(len, &mut used);
        } else if let Some(len) = lexicon::longest_phrase(lexicon::LITTLE, &tokens, at) {
            little = true;
            at = take(len, &mut used);
        } else if let Some(len) = lexicon::longest_phrase(lexicon::VAGUE, &tokens, at) {
            vague = Some(said(len));
            at = take(len, &mut used);
        } else if matches!(tokens[at].as_str(), "a" | "an" | "one")
            && container_at(&tokens, at + 1).is_some()
        {
            // "a glass of coke": a full one.
            let (len, name) = container_at(&tokens, at + 1).unwrap_or((1, None));
            fill = true;
            if let Some(c) = name {
                containers.push(c.to_string());
            }
            at = take(len + 1, &mut used);
        } else if let Some((len, ml)) = article_unit(&tokens, at) {
            // "a pint of beer", "a liter of water": one of the unit.
            amounts.push((Amount::VolumeMl(ml), said(len)));
            at = take(len, &mut used);
        } else if let Some((len, name)) = container_at(&tokens, at) {
            if let Some(c) = name {
                containers.push(c.to_string());
            }
            at = take(len, &mut used);
        } else if let Some(len) = lexicon::longest_phrase(lexicon::ANY_DRINK, &tokens, at) {
            any_drink = true;
            at = take(len, &mut used);
        } else if lexicon::UNSTOCKED_DRINKS.contains(&tokens[at].as_str()) {
            unstocked.get_or_insert_with(|| tokens[at].clone());
            at = take(1, &mut used);
        } else if let Some((len, what)) = lexicon::longest(lexicon::OTHER_UNITS, &tokens, at) {
            if tokens[at].len() > 1 {
                return Err(Refusal::NotAVolume {
                    words: said(len),
                    measures: what,
                });
            }
            at += 1;
        } else if let Some(len) = lexicon::longest_phrase(lexicon::PERCENT, &tokens, at) {
            orphan_units.push((Unit::Percent, said(len)));
            at = take(len, &mut used);
        } else if let Some((len, ml)) = lexicon::longest(lexicon::VOLUME_UNITS, &tokens, at) {
            // One-letter units ("l") alone are more often a slip than a
            // unit; they count only after a number.
            if tokens[at].len() > 1 {
                orphan_units.push((Unit::Volume(ml), said(len)));
                at = take(len, &mut used);
            } else {
                at += 1;
            }
        } else {
            at += 1;
        }
    }

    // What is left: fillers, or words the parser does not know. A word
    // right after "of" stands where a drink would ("a glass of milk").
    let mut ignored = Vec::new();
    for (k, t) in tokens.iter().enumerate() {
        if used[k] || lexicon::FILLERS.contains(&t.as_str()) {
            continue;
        }
        let after_of = k > 0 && tokens[k - 1] == "of" && drinks.is_empty() && families.is_empty();
        if after_of && unstocked.is_none() {
            unstocked = Some(t.clone());
        } else {
            ignored.push(t.clone());
        }
    }

    let nothing = amounts.is_empty()
        && drinks.is_empty()
        && families.is_empty()
        && containers.is_empty()
        && unstocked.is_none()
        && !(fill || little || any_drink)
        && vague.is_none()
        && orphan_units.is_empty();
    if nothing {
        return Err(Refusal::Nonsense {
            text: text.trim().chars().take(60).collect(),
        });
    }

    // One amount: two said differently are a mix-up, not a choice.
    let mut distinct: Vec<(Amount, String)> = Vec::new();
    for (a, w) in amounts {
        if !distinct.iter().any(|(b, _)| *b == a) {
            distinct.push((a, w));
        }
    }
    if let Some((_, unit_words)) = orphan_units.first() {
        if let Some((_, amount_words)) = distinct.first() {
            return Err(Refusal::TwoAmounts {
                first: amount_words.clone(),
                second: unit_words.clone(),
            });
        }
    }
    if distinct.len() > 1 {
        return Err(Refusal::TwoAmounts {
            first: distinct[0].1.clone(),
            second: distinct[1].1.clone(),
        });
    }
    let (amount, amount_words) = match distinct.pop() {
        Some((a, w)) => (Some(a), w),
        None => match (orphan_units.first(), fill, little, vague) {
            (Some((unit, w)), _, _, _) => (Some(Amount::UnitOnly(*unit)), w.clone()),
            (None, true, _, _) => (Some(Amount::Fill), "fill it".to_string()),
            (None, false, true, _) => (Some(Amount::Little), "a little".to_string()),
            (None, false, false, Some(w)) => (Some(Amount::Vague(w.clone())), w),
            (None, false, false, None) => (None, String::new()),
        },
    };

    let mut names: Vec<String> = Vec::new();
    for (name, _) in &drinks {
        if !names.contains(name) {
            names.push(name.clone());
        }
    }
    let drink = if names.len() > 1 {
        DrinkSaid::OneOf {
            words: drinks
                .iter()
                .map(|(_, w)| w.clone())
                .collect::<Vec<_>>()
                .join(" and "),
            names,
        }
    } else if let Some((name, words)) = drinks.into_iter().next() {
        DrinkSaid::Named { name, words }
    } else if let Some(u) = unstocked {
        DrinkSaid::Unstocked(u)
    } else if let Some((words, names)) = families.into_iter().next() {
        DrinkSaid::OneOf { words, names }
    } else if any_drink {
        DrinkSaid::Any
    } else {
        DrinkSaid::None
    };
    let mut containers_named: Vec<String> = Vec::new();
    for c in containers {
        if !containers_named.contains(&c) {
            containers_named.push(c);
        }
    }
    Ok(Said {
        drink,
        container: containers_named.first().cloned(),
        containers_named,
        amount,
        amount_words,
        ignored,
    })
}

/// "a pint", "an ounce": one unit of volume (not "a cup", the container,
/// nor "a can", the whole can).
fn article_unit(tokens: &[String], at: usize) -> Option<(usize, f64)> {
    if !matches!(tokens[at].as_str(), "a" | "an") {
        return None;
    }
    let (len, ml) = lexicon::longest(lexicon::VOLUME_UNITS, tokens, at + 1)?;
    (ml != CAN_UNIT && tokens[at + 1] != "cup" && tokens[at + 1].len() > 1).then_some((len + 1, ml))
}

fn amount_is_zero(a: &Amount) -> bool {
    match a {
        Amount::LevelPct(v) | Amount::VolumeMl(v) | Amount::Cans(v) | Amount::Bare(v) => *v == 0.0,
        _ => false,
    }
}

/// Where a number's phrase ends, and the container it named.
struct After {
    end: usize,
    container: Option<String>,
}

/// A container word at `at` ("bowl", "measuring cup", "glass"): its
/// length and pour-sim's name (`None`: whatever container is there).
fn container_at(tokens: &[String], at: usize) -> Option<(usize, Option<&'static str>)> {
    if let Some(found) = lexicon::longest(lexicon::CONTAINERS, tokens, at) {
        return Some(found);
    }
    // "glasses", "bowls": counted containers.
    let word = tokens.get(at)?;
    [word.strip_suffix("es"), word.strip_suffix('s')]
        .into_iter()
        .flatten()
        .find_map(|single| lexicon::longest(lexicon::CONTAINERS, &[single.to_string()], 0))
}

/// What the number at `end - n.len .. end` counts: a unit, a container
/// ("half a glass"), or nothing said (a bare number, or a fraction of the
/// container when it is one: "fill it to a third").
fn amount_after(
    tokens: &[String],
    end: usize,
    n: numbers::Number,
) -> Result<(Amount, After), Refusal> {
    let t = |k: usize| tokens.get(k).map(String::as_str);
    let mut at = end;
    // "half of", "half a", "two thirds of the".
    let skip_articles = |mut k: usize| {
        while matches!(
            t(k),
            Some("of" | "a" | "an" | "the" | "it's" | "its" | "your" | "my" | "that" | "this")
        ) {
            k += 1;
        }
        k
    };
    if let Some(len) = lexicon::longest_phrase(lexicon::PERCENT, tokens, at) {
        at += len;
        let (end, container) = trailing_container(tokens, at);
        return Ok((Amount::LevelPct(n.value), After { end, container }));
    }
    // A fraction of a unit: "half a liter", "a quarter of a cup" is the
    // container (below), "a quarter liter" a volume.
    let unit_from = if n.kind == NumberKind::Fraction {
        skip_articles(at)
    } else {
        at
    };
    let is_container_cup = n.kind == NumberKind::Fraction && t(unit_from) == Some("cup");
    if !is_container_cup {
        if let Some((len, ml)) = lexicon::longest(lexicon::VOLUME_UNITS, tokens, unit_from) {
            let after = unit_from + len;
            let (end, container) = trailing_container(tokens, after);
            let amount = if ml == CAN_UNIT {
                Amount::Cans(n.value)
            } else {
                Amount::VolumeMl(n.value * ml)
            };
            return Ok((amount, After { end, container }));
        }
    }
    if let Some((len, what)) = lexicon::longest(lexicon::OTHER_UNITS, tokens, at) {
        return Err(Refusal::NotAVolume {
            words: tokens[end - n.len..at + len].join(" "),
            measures: what,
        });
    }
    // A fraction of the container: "half a glass", "two thirds full",
    // "three quarters of the bowl", "halfway".
    let k = skip_articles(at);
    if let Some((len, name)) = container_at(tokens, k) {
        if n.kind == NumberKind::Count {
            // "one glass", "two glasses": glasses counted.
            if n.value == 1.0 {
                return Ok((
                    Amount::Fill,
                    After {
                        end: k + len,
                        container: name.map(str::to_string),
                    },
                ));
            }
            return Err(Refusal::SeveralGlasses {
                words: tokens[end - n.len..k + len].join(" "),
            });
        }
        let (end, container) = (k + len, name.map(str::to_string));
        let end = if t(end) == Some("full") { end + 1 } else { end };
        return Ok((Amount::LevelPct(100.0 * n.value), After { end, container }));
    }
    if n.kind == NumberKind::Fraction {
        let end = if matches!(t(at), Some("full" | "way")) {
            at + 1
        } else {
            at
        };
        return Ok((
            Amount::LevelPct(100.0 * n.value),
            After {
                end,
                container: None,
            },
        ));
    }
    // A count followed by a word the parser does not know as a unit.
    if let Some(word) = t(at) {
        let known = lexicon::FILLERS.contains(&word)
            || lexicon::longest(lexicon::DRINKS, tokens, at).is_some()
            || lexicon::longest(lexicon::DRINK_FAMILIES, tokens, at).is_some()
            || lexicon::UNSTOCKED_DRINKS.contains(&word)
            || lexicon::longest_phrase(lexicon::FILL, tokens, at).is_some()
            || lexicon::longest_phrase(lexicon::ANY_DRINK, tokens, at).is_some()
            || numbers::number_at(tokens, at).is_some()
            || word.starts_with('-');
        if !known {
            return Err(Refusal::UnknownUnit {
                words: tokens[end - n.len..=at].join(" "),
            });
        }
    }
    Ok((
        Amount::Bare(n.value),
        After {
            end,
            container: None,
        },
    ))
}

/// "... of the bowl", "... in the cup" after an amount: the container.
fn trailing_container(tokens: &[String], at: usize) -> (usize, Option<String>) {
    let mut k = at;
    if tokens.get(k).map(String::as_str) == Some("full") {
        return (k + 1, None);
    }
    while matches!(
        tokens.get(k).map(String::as_str),
        Some("of" | "a" | "an" | "the")
    ) {
        k += 1;
    }
    match container_at(tokens, k) {
        Some((len, name)) => {
            let end = k + len;
            let end = if tokens.get(end).map(String::as_str) == Some("full") {
                end + 1
            } else {
                end
            };
            (end, name.map(str::to_string))
        }
        None => (at, None),
    }
}
