//! Scenarios: scripted changes of the scene during a run, for the pre-pour
//! checks and the container watchdog.

/// When a scenario acts, ms of sim time.
pub const CHANGE_AT_MS: u64 = 4000;
/// When the cup is taken away mid-pour, ms of sim time (the initial pour
/// ends at about 1 s).
pub const REMOVE_AT_MS: u64 = 3000;

/// A scripted run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// Nothing changes.
    Plain,
    /// No container at first; the container is placed after a few seconds.
    NoCupThenCup,
    /// An opaque mug at first, replaced by the (transparent) container after
    /// a few seconds, before anything is poured.
    MugThenGlass,
    /// The container is taken away in the middle of the pour.
    CupRemoved,
    CanNearlyEmpty,
}

/// Every scenario with its name and what it does.
/// What is left in the can of `can-nearly-empty`, ml: less than a 40 %
/// cup, so every target from there runs it empty.
pub const NEARLY_EMPTY_CAN_ML: f64 = 60.0;

pub const SCENARIOS: [(Scenario, &str, &str); 5] = [
    (Scenario::Plain, "plain", "nothing changes"),
    (
        Scenario::NoCupThenCup,
        "no-cup-then-cup",
        "no container at first, the container placed at 4 s",
    ),
    (
        Scenario::MugThenGlass,
        "mug-then-glass",
        "an opaque mug at first, replaced by the container at 4 s",
    ),
    (
        Scenario::CupRemoved,
        "cup-removed",
        "the container taken away at 3 s, mid-pour",
    ),
    (
        Scenario::CanNearlyEmpty,
        "can-nearly-empty",
        "the can holds only 60 ml: it runs empty before the target",
    ),
];

/// An unknown scenario name.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown scenario '{name}'; known: {known}")]
pub struct UnknownScenario {
    pub name: String,
    pub known: String,
}

impl Scenario {
    /// The scenario called `name`.
    pub fn parse(name: &str) -> Result<Scenario, UnknownScenario> {
        SCENARIOS
            .iter()
            .find(|(_, n, _)| *n == name)
            .map(|(s, _, _)| *s)
            .ok_or_else(|| UnknownScenario {
                name: name.to_string(),
                known: SCENARIOS
                    .iter()
                    .map(|(_, n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", "),
            })
    }

    /// The scenario's name.
    pub fn name(self) -> &'static str {
        SCENARIOS
            .iter()
            .find(|(s, _, _)| *s == self)
            .map_or("plain", |(_, n, _)| n)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scenario_names_round_trip_works() {
        for (s, name, _) in SCENARIOS {
            assert_eq!(Scenario::parse(name), Ok(s));
            assert_eq!(s.name(), name);
        }
    }

    #[test]
    fn scenario_unknown_fails() {
        let e = Scenario::parse("flood").unwrap_err();
        assert!(e.to_string().contains("no-cup-then-cup"));
    }
}
