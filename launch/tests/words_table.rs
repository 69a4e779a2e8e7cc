//! Requests in words, table-driven: each phrasing with the request, the
//! clarifying question or the refusal it must give; and a property test
//! that no input panics the parser or gets past the controller's limits.

use launch::words::{self, Catalogue, ContainerInfo, ControllerLimits, Defaults, Interpretation};
use proptest::prelude::*;

/// The volume curve of a profile (`[z_mm, r_mm]`, piecewise linear), at
/// every 1 % of the height: what pour-sim's data files give for the same
/// profile (`pour-sim --list --json`).
fn profile_curve(profile_mm: &[[f64; 2]]) -> Vec<[f64; 2]> {
    let height = profile_mm[profile_mm.len() - 1][0];
    let radius_at = |z: f64| {
        for w in profile_mm.windows(2) {
            if z <= w[1][0] {
                let t = (z - w[0][0]) / (w[1][0] - w[0][0]);
                return w[0][1] + t * (w[1][1] - w[0][1]);
            }
        }
        profile_mm[profile_mm.len() - 1][1]
    };
    // Frustum slices of 0.01 mm: exact enough for a table's 0.2 %.
    let mut curve = vec![[0.0, 0.0]];
    let mut volume_mm3 = 0.0;
    let steps = 10_000;
    for k in 1..=steps {
        let (z0, z1) = (
            height * (k - 1) as f64 / steps as f64,
            height * k as f64 / steps as f64,
        );
        let (r0, r1) = (radius_at(z0), radius_at(z1));
        volume_mm3 += std::f64::consts::PI * (z1 - z0) * (r0 * r0 + r0 * r1 + r1 * r1) / 3.0;
        if k % (steps / 100) == 0 {
            curve.push([(k / (steps / 100)) as f64, volume_mm3 / 1000.0]);
        }
    }
    curve
}

/// pour-sim's containers and rt-control's default limits.
fn catalogue() -> Catalogue {
    let container = |name: &str, transparent: bool, profile: &[[f64; 2]]| {
        ContainerInfo::new(name, transparent, profile_curve(profile)).expect("curve")
    };
    Catalogue::new(
        ["coke", "mtn-dew", "sprite", "water", "beer"]
            .map(String::from)
            .to_vec(),
        vec![
            container("cup", true, &[[0.0, 35.0], [91.7, 35.0]]),
            container("measuring-cup", true, &[[0.0, 36.0], [70.5, 40.0]]),
            container(
                "bowl",
                true,
                &[
                    [0.0, 48.0],
                    [3.0, 57.0],
                    [8.0, 62.5],
                    [15.0, 66.5],
                    [28.0, 69.0],
                    [48.0, 71.0],
                ],
            ),
            container("mug", false, &[[0.0, 40.0], [95.0, 40.0]]),
            ContainerInfo {
                name: "none".into(),
                present: false,
                transparent: false,
                capacity_ml: 0.0,
                volume_curve: Vec::new(),
            },
        ],
        ControllerLimits::default(),
    )
    .expect("catalogue")
}

/// What a phrasing must give.
#[derive(Debug, Clone, Copy)]
enum Expect {
    /// drink, container, level % of the height.
    Level(&'static str, &'static str, f64),
    /// drink, container, a volume (its level by the container's curve).
    Volume(&'static str, &'static str, f64),
    /// A question containing this.
    Ask(&'static str),
    /// A refusal containing this.
    Refuse(&'static str),
}

use Expect::{Ask, Level, Refuse, Volume};

/// `(words, default drink, expected)`; the default container is the cup.
const TABLE: &[(&str, Option<&str>, Expect)] = &[
    // The examples.
    ("half a glass of coke", None, Level("coke", "cup", 50.0)),
    ("fill it to 70 percent", Some("water"), Level("water", "cup", 70.0)),
    ("200 ml of sprite", None, Volume("sprite", "cup", 200.0)),
    ("a little water", None, Level("water", "cup", 30.0)),
    ("top it up", Some("coke"), Level("coke", "cup", 91.0)),
    (
        "could you please pour me half a glass of coke, thanks",
        None,
        Level("coke", "cup", 50.0),
    ),
    ("fill the bowl halfway with water", None, Level("water", "bowl", 50.0)),
    ("3/4 of a cup of sprite", None, Level("sprite", "cup", 75.0)),
    ("two and a half dl of coke", None, Volume("coke", "cup", 250.0)),
    ("a pint of beer", None, Refuse("more than the cup holds")),
    ("pour nothing", None, Refuse("not pouring")),
    (".5 third ml of coke", None, Refuse("nothing to pour")),
    // Percentages.
    ("70% coke", None, Level("coke", "cup", 70.0)),
    ("coke to 40 per cent", None, Level("coke", "cup", 40.0)),
    ("fill the glass 55.5 percent full of water", None, Level("water", "cup", 55.5)),
    ("sixty percent of the cup with beer", None, Level("beer", "cup", 60.0)),
    ("Pour me 80 % Sprite please", None, Level("sprite", "cup", 80.0)),
    ("95 percent coke", None, Level("coke", "cup", 91.0)),
    ("100% water", None, Level("water", "cup", 91.0)),
    // Fractions.
    ("a third of a glass of water", None, Level("water", "cup", 33.3)),
    ("two thirds of the cup, coke", None, Level("coke", "cup", 66.7)),
    ("three quarters full of lager", None, Level("beer", "cup", 75.0)),
    ("a quarter of the bowl with cola", None, Level("coke", "bowl", 25.0)),
    ("fill it halfway with sprite", None, Level("sprite", "cup", 50.0)),
    ("half full please, water", None, Level("water", "cup", 50.0)),
    ("1/2 glass of coke", None, Level("coke", "cup", 50.0)),
    ("½ a glass of water", None, Level("water", "cup", 50.0)),
    ("fill the bowl to a third with water", None, Level("water", "bowl", 33.3)),
    // Volumes and units.
    ("200ml of water", None, Volume("water", "cup", 200.0)),
    ("two hundred ml of coke", None, Volume("coke", "cup", 200.0)),
    ("two hundred and fifty millilitres of coke", None, Volume("coke", "cup", 250.0)),
    ("0.2 l of water", None, Volume("water", "cup", 200.0)),
    ("a quarter liter of sprite", None, Volume("sprite", "cup", 250.0)),
    ("8 fl oz of coke", None, Volume("coke", "cup", 236.588)),
    ("six fluid ounces of mountain dew", None, Volume("mtn-dew", "cup", 177.441)),
    ("1 cup of water", None, Volume("water", "cup", 236.588)),
    ("one and a half dl of beer", None, Volume("beer", "cup", 150.0)),
    ("150 cc of soda water", None, Volume("water", "cup", 150.0)),
    ("25 cl of lemon-lime", None, Volume("sprite", "cup", 250.0)),
    ("200 ml of sprite in the measuring cup", None, Volume("sprite", "measuring-cup", 200.0)),
    ("300 ml of water into the bowl", None, Volume("water", "bowl", 300.0)),
    ("the whole can into the bowl", Some("coke"), Volume("coke", "bowl", 355.0)),
    ("1,5 dl water", None, Volume("water", "cup", 150.0)),
    // Drinks and their synonyms.
    ("half a glass of Coca-Cola", None, Level("coke", "cup", 50.0)),
    ("half a glass of mtn dew", None, Level("mtn-dew", "cup", 50.0)),
    ("half a glass of Mountain Dew", None, Level("mtn-dew", "cup", 50.0)),
    ("half a glass of pilsner", None, Level("beer", "cup", 50.0)),
    ("half a glass of sparkling water", None, Level("water", "cup", 50.0)),
    ("a glass of lemon lime soda", None, Level("sprite", "cup", 91.0)),
    ("a cup of water", None, Level("water", "cup", 91.0)),
    ("fill the mug with coke", None, Volume("coke", "mug", 355.0)),
    ("fill the bowl with beer", None, Volume("beer", "bowl", 355.0)),
    ("a little coke in the bowl", None, Level("coke", "bowl", 30.0)),
    ("half the measuring jug of water", None, Level("water", "measuring-cup", 50.0)),
    // One question.
    ("fill it to 70 percent", None, Ask("Which drink")),
    ("top it up", None, Ask("Which drink")),
    ("some soda", None, Ask("Which soda")),
    ("half a glass of pop", None, Ask("coke, mtn-dew or sprite")),
    ("coke", None, Ask("How much coke")),
    ("some water", None, Ask("How much water")),
    ("pour me a drink", Some("water"), Ask("How much water")),
    ("pour 60 of coke", None, Ask("60 what")),
    ("coke and sprite, half a glass", None, Ask("Which coke and sprite")),
    ("half a glass of coke in the bowl or the cup", None, Ask("Into the bowl or the cup")),
    ("ml of water", None, Ask("How many ml")),
    // Too much: the most the container takes.
    ("500 ml of water", None, Refuse("the most it takes is 321 ml, 91 %")),
    ("150 percent coke", None, Refuse("more than the cup holds")),
    ("2 cups of water", None, Refuse("more than the cup holds")),
    ("half a liter of sprite", None, Refuse("more than the cup holds")),
    ("the whole can into the cup", Some("coke"), Refuse("the most it takes is 321 ml")),
    ("a million ml of coke", None, Refuse("more than the cup holds")),
    ("1,000 ml of coke", None, Refuse("more than the cup holds")),
    ("400 ml of water in the bowl", None, Refuse("more than one can holds (355 ml)")),
    ("80 percent of the bowl with coke", None, Refuse("more than one can holds")),
    ("a gallon of beer", None, Refuse("more than the cup holds")),
    // Nonsense, negative, zero, unit mix-ups.
    ("", None, Refuse("nothing was asked")),
    ("   ?!  ", None, Refuse("nothing was asked")),
    ("asdf qwerty", None, Refuse("could not make out")),
    ("the quick brown fox", None, Refuse("could not make out")),
    ("-50 ml of coke", None, Refuse("negative")),
    ("minus twenty percent of water", None, Refuse("negative")),
    ("0 ml of water", None, Refuse("nothing to pour")),
    ("zero percent coke", None, Refuse("nothing to pour")),
    ("200 grams of coke", None, Refuse("a weight")),
    ("5 cm of water", None, Refuse("a length")),
    ("pour coke at 90 degrees", None, Refuse("an angle")),
    ("70 percent 200 ml of coke", None, Refuse("two amounts")),
    ("half a glass, 200 ml, of water", None, Refuse("two amounts")),
    ("200 ml percent of coke", None, Refuse("two amounts")),
    ("200 bananas of coke", None, Refuse("not a unit")),
    ("two glasses of coke", None, Refuse("one glass at a time")),
    ("don't pour coke", None, Refuse("not pouring")),
    ("a glass of milk", None, Refuse("there is no milk")),
    ("half a glass of orange juice", None, Refuse("there is no orange")),
    ("200 ml of unobtainium", None, Refuse("there is no unobtainium")),
    ("99999999999999999999999999999999999999999999999999 ml of coke", None, Refuse("more than the cup holds")),
    ("coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke coke", None, Refuse("longer than")),
];

fn expected_level(e: Expect, catalogue: &Catalogue) -> Option<(&'static str, &'static str, f64)> {
    match e {
        Level(d, c, l) => Some((d, c, l)),
        Volume(d, c, v) => {
            let curve = catalogue.container(c).expect("container in catalogue");
            Some((d, c, curve.level_pct_at(v)))
        }
        Ask(_) | Refuse(_) => None,
    }
}

#[test]
fn words_table_works() {
    let catalogue = catalogue();
    let mut failures = Vec::new();
    for (text, drink, expect) in TABLE {
        let defaults = Defaults {
            drink: drink.map(String::from),
            container: "cup".into(),
        };
        let got = words::interpret(text, &catalogue, &defaults);
        let ok = match (expect, &got) {
            (Ask(part), Interpretation::Ask(q)) => q.text.contains(part),
            (Refuse(part), Interpretation::Refuse(r)) => r.to_string().contains(part),
            (Level(..) | Volume(..), Interpretation::Pour(p)) => {
                let (d, c, level) = expected_level(*expect, &catalogue).expect("a level");
                p.drink == d && p.container == c && (p.target_level_pct - level).abs() <= 0.2
            }
            _ => false,
        };
        if !ok {
            failures.push(format!("{text:?}: expected {expect:?}, got {got:?}"));
        }
    }
    assert!(TABLE.len() >= 60, "{} phrasings", TABLE.len());
    assert!(
        failures.is_empty(),
        "{} of {} failed:\n{}",
        failures.len(),
        TABLE.len(),
        failures.join("\n")
    );
}

/// A question's answer completes the request it was about.
#[test]
fn words_reply_completes_question_works() {
    let catalogue = catalogue();
    let defaults = Defaults {
        drink: None,
        container: "cup".into(),
    };
    let steps: &[(&str, &str, Expect)] = &[
        ("fill it to 70 percent", "coke", Level("coke", "cup", 70.0)),
        ("some water", "200 ml", Volume("water", "cup", 200.0)),
        ("pour 60 of coke", "percent", Level("coke", "cup", 60.0)),
        ("pour 60 of coke", "ml", Volume("coke", "cup", 60.0)),
        ("ml of water", "200", Volume("water", "cup", 200.0)),
        ("some soda", "sprite", Ask("How much sprite")),
        (
            "half a glass of pop",
            "mountain dew",
            Level("mtn-dew", "cup", 50.0),
        ),
        ("top it up", "the moon", Refuse("could not make out")),
    ];
    for (first, reply, expect) in steps {
        let Interpretation::Ask(q) = words::interpret(first, &catalogue, &defaults) else {
            panic!("{first:?} asks no question");
        };
        let got = words::interpret_reply(reply, &q, &catalogue, &defaults);
        let ok = match (expect, &got) {
            (Ask(part), Interpretation::Ask(q)) => q.text.contains(part),
            (Refuse(part), Interpretation::Refuse(r)) => r.to_string().contains(part),
            (Level(..) | Volume(..), Interpretation::Pour(p)) => {
                let (d, c, level) = expected_level(*expect, &catalogue).expect("a level");
                p.drink == d && p.container == c && (p.target_level_pct - level).abs() <= 0.2
            }
            _ => false,
        };
        assert!(
            ok,
            "{first:?} then {reply:?}: expected {expect:?}, got {got:?}"
        );
    }
}

/// Words from the parser's own vocabulary, in any order, with numbers.
fn phrase() -> impl Strategy<Value = String> {
    let word = prop::sample::select(vec![
        "half",
        "a",
        "glass",
        "of",
        "coke",
        "ml",
        "percent",
        "%",
        "fill",
        "it",
        "to",
        "top",
        "up",
        "two",
        "hundred",
        "and",
        "fifty",
        "third",
        "quarters",
        "three",
        "l",
        "fl",
        "oz",
        "cups",
        "bowl",
        "measuring",
        "cup",
        "the",
        "whole",
        "can",
        "some",
        "soda",
        "water",
        "minus",
        "-",
        "1/2",
        "½",
        "million",
        "little",
        "don't",
        "grams",
        "in",
        "lemon-lime",
        "0",
        "1,000",
        ".5",
    ]);
    let number = (-1e6f64..1e9).prop_map(|v| format!("{v}"));
    prop::collection::vec(
        prop_oneof![3 => word.prop_map(String::from), 1 => number],
        0..14,
    )
    .prop_map(|w| w.join(" "))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(2000))]

    /// Any string: no panic, and a pour is always inside the controller's
    /// limits (a level in (0, 91] %, no more than one can).
    #[test]
    fn words_any_input_within_limits_works(text in prop_oneof![any::<String>(), "\\PC{0,120}", phrase()]) {
        let catalogue = catalogue();
        for container in ["cup", "bowl", "measuring-cup", "mug"] {
            let defaults = Defaults { drink: Some("coke".into()), container: container.into() };
            if let Interpretation::Pour(p) = words::interpret(&text, &catalogue, &defaults) {
                prop_assert!(p.target_level_pct > 0.0 && p.target_level_pct <= 91.0, "{text:?}: {p:?}");
                prop_assert!(p.expected_volume_ml <= 355.5, "{text:?}: {p:?}");
                prop_assert!(catalogue.has_drink(&p.drink), "{text:?}: {p:?}");
            }
        }
    }
}
