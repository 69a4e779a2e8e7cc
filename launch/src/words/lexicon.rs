//! The words the parser knows, as tables: drinks and their synonyms,
//! containers, units, and the phrases for "fill it", "a little" and the
//! like. Each entry is a sequence of tokens (hyphens split words, so
//! "lemon-lime" is `["lemon", "lime"]`).

/// Drink synonyms to pour-sim's names. Soda water, sparkling water and
/// club soda pour as `water`: the same density, and the camera sees
/// whatever head they raise (the cell stocks no carbonated water of its
/// own).
pub const DRINKS: &[(&[&str], &str)] = &[
    (&["coke"], "coke"),
    (&["cokes"], "coke"),
    (&["cola"], "coke"),
    (&["coca", "cola"], "coke"),
    (&["coca", "cola", "classic"], "coke"),
    (&["coke", "classic"], "coke"),
    (&["mountain", "dew"], "mtn-dew"),
    (&["mtn", "dew"], "mtn-dew"),
    (&["mt", "dew"], "mtn-dew"),
    (&["dew"], "mtn-dew"),
    (&["sprite"], "sprite"),
    (&["lemon", "lime"], "sprite"),
    (&["lemon", "lime", "soda"], "sprite"),
    (&["water"], "water"),
    (&["still", "water"], "water"),
    (&["tap", "water"], "water"),
    (&["soda", "water"], "water"),
    (&["sparkling", "water"], "water"),
    (&["club", "soda"], "water"),
    (&["h2o"], "water"),
    (&["beer"], "beer"),
    (&["beers"], "beer"),
    (&["lager"], "beer"),
    (&["pilsner"], "beer"),
    (&["pils"], "beer"),
];

/// Words for several of the drinks at once: asked about, never guessed.
/// Each names the drinks (pour-sim's names) it could mean.
pub const DRINK_FAMILIES: &[(&[&str], &[&str])] = &[
    (&["soda"], &["coke", "mtn-dew", "sprite"]),
    (&["pop"], &["coke", "mtn-dew", "sprite"]),
    (&["soft", "drink"], &["coke", "mtn-dew", "sprite"]),
    (&["fizzy", "drink"], &["coke", "mtn-dew", "sprite"]),
    (&["fizzy"], &["coke", "mtn-dew", "sprite", "beer"]),
];

/// Words that ask for a drink without naming one.
pub const ANY_DRINK: &[&[&str]] = &[&["drink"], &["beverage"], &["something"], &["anything"]];

/// Drinks a person may ask for that the cell has no can of: refused by
/// name rather than ignored.
pub const UNSTOCKED_DRINKS: &[&str] = &[
    "milk",
    "juice",
    "wine",
    "tea",
    "coffee",
    "lemonade",
    "pepsi",
    "fanta",
    "7up",
    "whisky",
    "whiskey",
    "vodka",
    "gin",
    "rum",
    "champagne",
    "prosecco",
    "cider",
    "ale",
    "stout",
    "smoothie",
    "soup",
    "oil",
    "vinegar",
    "ketchup",
    "orange",
    "apple",
    "cranberry",
    "tonic",
    "gasoline",
    "petrol",
    "sand",
];

/// Container words: pour-sim's name, or `None` for a word that means
/// whatever container is under the can ("a glass", "it").
pub const CONTAINERS: &[(&[&str], Option<&str>)] = &[
    (&["measuring", "cup"], Some("measuring-cup")),
    (&["measuring", "jug"], Some("measuring-cup")),
    (&["jug"], Some("measuring-cup")),
    (&["bowl"], Some("bowl")),
    (&["mug"], Some("mug")),
    (&["cup"], Some("cup")),
    (&["glass"], None),
    (&["tumbler"], None),
    (&["container"], None),
    (&["it"], None),
];

/// What one unit of volume is in ml (US customary for fl oz, cups,
/// pints: the cans are American).
pub const VOLUME_UNITS: &[(&[&str], f64)] = &[
    (&["ml"], 1.0),
    (&["mls"], 1.0),
    (&["milliliter"], 1.0),
    (&["milliliters"], 1.0),
    (&["millilitre"], 1.0),
    (&["millilitres"], 1.0),
    (&["cc"], 1.0),
    (&["cl"], 10.0),
    (&["centiliter"], 10.0),
    (&["centiliters"], 10.0),
    (&["centilitre"], 10.0),
    (&["centilitres"], 10.0),
    (&["dl"], 100.0),
    (&["deciliter"], 100.0),
    (&["deciliters"], 100.0),
    (&["decilitre"], 100.0),
    (&["decilitres"], 100.0),
    (&["l"], 1000.0),
    (&["liter"], 1000.0),
    (&["liters"], 1000.0),
    (&["litre"], 1000.0),
    (&["litres"], 1000.0),
    (&["fl", "oz"], FL_OZ_ML),
    (&["fl", "ounce"], FL_OZ_ML),
    (&["fl", "ounces"], FL_OZ_ML),
    (&["fluid", "ounce"], FL_OZ_ML),
    (&["fluid", "ounces"], FL_OZ_ML),
    (&["floz"], FL_OZ_ML),
    (&["oz"], FL_OZ_ML),
    (&["ounce"], FL_OZ_ML),
    (&["ounces"], FL_OZ_ML),
    (&["cup"], CUP_ML),
    (&["cups"], CUP_ML),
    (&["pint"], PINT_ML),
    (&["pints"], PINT_ML),
    (&["tablespoon"], 14.787),
    (&["tablespoons"], 14.787),
    (&["tbsp"], 14.787),
    (&["teaspoon"], 4.929),
    (&["teaspoons"], 4.929),
    (&["tsp"], 4.929),
    (&["gallon"], 3785.41),
    (&["gallons"], 3785.41),
    (&["can"], CAN_UNIT),
    (&["cans"], CAN_UNIT),
];

/// A US fluid ounce, ml.
pub const FL_OZ_ML: f64 = 29.5735;
/// A US customary cup, ml.
pub const CUP_ML: f64 = 236.588;
/// A US pint, ml.
pub const PINT_ML: f64 = 473.176;
/// Stands for "a can" as a unit: the can's fill, which the controller
/// knows (`ControllerLimits::can_fill_ml`).
pub const CAN_UNIT: f64 = -1.0;

/// Units that are not volumes or levels, with what they measure.
pub const OTHER_UNITS: &[(&[&str], &str)] = &[
    (&["g"], "a weight"),
    (&["gram"], "a weight"),
    (&["grams"], "a weight"),
    (&["kg"], "a weight"),
    (&["kilo"], "a weight"),
    (&["kilos"], "a weight"),
    (&["kilogram"], "a weight"),
    (&["kilograms"], "a weight"),
    (&["lb"], "a weight"),
    (&["lbs"], "a weight"),
    (&["pound"], "a weight"),
    (&["pounds"], "a weight"),
    (&["mm"], "a length"),
    (&["cm"], "a length"),
    (&["centimeters"], "a length"),
    (&["centimetres"], "a length"),
    (&["m"], "a length"),
    (&["meter"], "a length"),
    (&["meters"], "a length"),
    (&["metre"], "a length"),
    (&["metres"], "a length"),
    (&["inch"], "a length"),
    (&["inches"], "a length"),
    (&["foot"], "a length"),
    (&["feet"], "a length"),
    (&["degree"], "an angle"),
    (&["degrees"], "an angle"),
    (&["deg"], "an angle"),
    (&["s"], "a time"),
    (&["sec"], "a time"),
    (&["second"], "a time"),
    (&["seconds"], "a time"),
    (&["minute"], "a time"),
    (&["minutes"], "a time"),
    (&["min"], "a time"),
];

/// Level units: the amount is % of the container's height.
pub const PERCENT: &[&[&str]] = &[
    &["%"],
    &["percent"],
    &["per", "cent"],
    &["pct"],
    &["percentage"],
];

/// Fill to the controller's capacity limit.
pub const FILL: &[&[&str]] = &[
    &["top", "it", "up"],
    &["top", "it", "off"],
    &["top", "up"],
    &["top", "off"],
    &["fill", "it", "up"],
    &["fill", "up"],
    &["fill", "it"],
    &["fill"],
    &["to", "the", "top"],
    &["to", "the", "brim"],
    &["to", "the", "rim"],
    &["all", "the", "way"],
    &["full"],
    &["brimming"],
];

/// A small amount, stated in the answer.
pub const LITTLE: &[&[&str]] = &[
    &["a", "little", "bit"],
    &["a", "little"],
    &["a", "bit"],
    &["a", "splash"],
    &["a", "drop"],
    &["a", "dash"],
    &["a", "touch"],
    &["a", "small", "amount"],
    &["a", "small"],
    &["little"],
    &["splash"],
];

/// Words that ask for an amount without saying it.
pub const VAGUE: &[&[&str]] = &[
    &["some"],
    &["a", "lot"],
    &["lots"],
    &["plenty"],
    &["a", "bunch"],
    &["more"],
    &["enough"],
    &["a", "large", "amount"],
    &["a", "big"],
    &["a", "few"],
];

/// The whole can.
pub const WHOLE_CAN: &[&[&str]] = &[
    &["the", "whole", "can"],
    &["the", "entire", "can"],
    &["a", "whole", "can"],
    &["a", "can"],
    &["whole", "can"],
    &["all", "of", "it"],
    &["the", "can"],
    &["everything"],
];

/// Words that say not to pour.
pub const NEGATIONS: &[&[&str]] = &[
    &["don't"],
    &["dont"],
    &["do", "not"],
    &["not"],
    &["never"],
    &["stop"],
    &["cancel"],
    &["no", "more"],
    &["nothing"],
    &["none"],
];

/// Words that say nothing about the pour.
pub const FILLERS: &[&str] = &[
    "pour",
    "me",
    "please",
    "pls",
    "could",
    "would",
    "can",
    "you",
    "i",
    "i'd",
    "id",
    "i'm",
    "like",
    "want",
    "need",
    "give",
    "get",
    "to",
    "the",
    "a",
    "an",
    "of",
    "in",
    "into",
    "inside",
    "up",
    "with",
    "and",
    "for",
    "just",
    "my",
    "this",
    "that",
    "thanks",
    "thank",
    "hey",
    "hi",
    "hello",
    "oh",
    "ok",
    "okay",
    "yes",
    "about",
    "around",
    "roughly",
    "approximately",
    "exactly",
    "make",
    "let's",
    "lets",
    "have",
    "may",
    "bring",
    "serve",
    "put",
    "it's",
    "its",
    "be",
    "is",
    "will",
    "shall",
    "robot",
    "franka",
    "panda",
    "cold",
    "nice",
    "fresh",
    "quick",
    "quickly",
    "now",
    "again",
    "then",
    "level",
    "way",
    "there",
    "so",
    "our",
    "your",
    "mine",
    "at",
    "on",
    "from",
    "filled",
    "pouring",
    "poured",
    "much",
    "how",
    "what",
    "one",
    "x",
    "amount",
    "volume",
    "height",
    "worth",
    "mostly",
];

/// The longest entry of `table` that matches `tokens` at `at`: its length
/// and its value.
pub fn longest<T: Copy>(
    table: &[(&[&str], T)],
    tokens: &[String],
    at: usize,
) -> Option<(usize, T)> {
    table
        .iter()
        .filter(|(words, _)| matches_at(words, tokens, at))
        .max_by_key(|(words, _)| words.len())
        .map(|(words, value)| (words.len(), *value))
}

/// The longest phrase of `phrases` that matches at `at`: its length.
pub fn longest_phrase(phrases: &[&[&str]], tokens: &[String], at: usize) -> Option<usize> {
    phrases
        .iter()
        .filter(|words| matches_at(words, tokens, at))
        .map(|words| words.len())
        .max()
}

fn matches_at(words: &[&str], tokens: &[String], at: usize) -> bool {
    at + words.len() <= tokens.len() && words.iter().zip(&tokens[at..]).all(|(w, t)| w == t)
}
