//! Tokens and numbers: "200ml" is `200`, `ml`; "two hundred and fifty" is
//! 250; "a third" is 1/3; "-5" and "minus five" are negative.

/// Longest request read, characters: a request is a sentence, and a
/// bounded input bounds the parser's work.
pub const MAX_CHARS: usize = 300;

/// The request as lower-case tokens: words (hyphens and spaces split
/// them, an apostrophe inside stays), numbers (`1.5`, `1,000` as `1000`,
/// `1/2`; a leading `-` kept), and `%`.
pub fn tokens(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    let chars: Vec<char> = text.chars().flat_map(char::to_lowercase).collect();
    let mut i = 0;
    while i < chars.len() {
        let c = chars[i];
        let next_digit = chars.get(i + 1).is_some_and(char::is_ascii_digit);
        let at_word_start = i == 0 || !chars[i - 1].is_alphanumeric();
        if c.is_ascii_digit()
            || (c == '.' && next_digit)
            || (c == '-' && next_digit && at_word_start)
        {
            let start = i;
            i += 1;
            while i < chars.len() {
                let d = chars[i];
                let digit_follows = chars.get(i + 1).is_some_and(char::is_ascii_digit);
                if d.is_ascii_digit() || ((d == '.' || d == ',' || d == '/') && digit_follows) {
                    i += 1;
                } else {
                    break;
                }
            }
            out.push(number_token(&chars[start..i]));
        } else if c.is_alphabetic() {
            let start = i;
            while i < chars.len()
                && (chars[i].is_alphanumeric()
                    || (chars[i] == '\'' && chars.get(i + 1).is_some_and(|n| n.is_alphabetic())))
            {
                i += 1;
            }
            out.push(chars[start..i].iter().collect());
        } else if let Some(fraction) = vulgar_fraction(c) {
            out.push(fraction.to_string());
            i += 1;
        } else {
            if c == '%' {
                out.push("%".to_string());
            }
            i += 1;
        }
    }
    out
}

/// A number's characters as a token: thousands separators dropped ("1,000"),
/// a decimal comma read as a point ("1,5").
fn number_token(chars: &[char]) -> String {
    let text: String = chars.iter().collect();
    let groups: Vec<&str> = text.split(',').collect();
    if groups.len() > 1
        && groups[1..]
            .iter()
            .all(|g| g.len() >= 3 && g[..3].chars().all(|c| c.is_ascii_digit()))
    {
        text.replace(',', "")
    } else {
        text.replace(',', ".")
    }
}

fn vulgar_fraction(c: char) -> Option<&'static str> {
    match c {
        '½' => Some("1/2"),
        '⅓' => Some("1/3"),
        '⅔' => Some("2/3"),
        '¼' => Some("1/4"),
        '¾' => Some("3/4"),
        _ => None,
    }
}

/// How a number was said: it decides whether "cup" after it is a unit
/// ("2 cups") or the container ("half a cup").
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NumberKind {
    /// Digits or number words: "200", "two hundred", "1.5".
    Count,
    /// A fraction in words or digits: "half", "a third", "1/2".
    Fraction,
}

/// A number phrase found in the tokens.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Number {
    pub value: f64,
    pub kind: NumberKind,
    /// Tokens it took.
    pub len: usize,
}

fn unit_word(t: &str) -> Option<f64> {
    let v = match t {
        "zero" | "nil" => 0.0,
        "one" => 1.0,
        "two" => 2.0,
        "three" => 3.0,
        "four" => 4.0,
        "five" => 5.0,
        "six" => 6.0,
        "seven" => 7.0,
        "eight" => 8.0,
        "nine" => 9.0,
        "ten" => 10.0,
        "eleven" => 11.0,
        "twelve" => 12.0,
        "thirteen" => 13.0,
        "fourteen" => 14.0,
        "fifteen" => 15.0,
        "sixteen" => 16.0,
        "seventeen" => 17.0,
        "eighteen" => 18.0,
        "nineteen" => 19.0,
        "twenty" => 20.0,
        "thirty" => 30.0,
        "forty" => 40.0,
        "fifty" => 50.0,
        "sixty" => 60.0,
        "seventy" => 70.0,
        "eighty" => 80.0,
        "ninety" => 90.0,
        "dozen" => 12.0,
        _ => return None,
    };
    Some(v)
}

fn scale_word(t: &str) -> Option<f64> {
    match t {
        "hundred" => Some(100.0),
        "thousand" => Some(1e3),
        "million" => Some(1e6),
        "billion" => Some(1e9),
        "trillion" => Some(1e12),
        _ => None,
    }
}

/// The denominator a word stands for: "third(s)" 3, "quarter(s)" 4.
fn denominator(t: &str) -> Option<f64> {
    match t {
        "half" | "halves" => Some(2.0),
        "third" | "thirds" => Some(3.0),
        "quarter" | "quarters" | "fourth" | "fourths" => Some(4.0),
        "fifth" | "fifths" => Some(5.0),
        "tenth" | "tenths" => Some(10.0),
        _ => None,
    }
}

/// A number in digits: "200", "1.5", "-5", "1/2".
fn digits(t: &str) -> Option<(f64, NumberKind)> {
    if let Some((a, b)) = t.split_once('/') {
        let (a, b): (f64, f64) = (a.parse().ok()?, b.parse().ok()?);
        return Some((a / b, NumberKind::Fraction));
    }
    if !t.chars().any(|c| c.is_ascii_digit()) {
        return None;
    }
    t.parse().ok().map(|v| (v, NumberKind::Count))
}

/// The number phrase starting at `at`, if any: digits with an optional
/// fraction after ("1 1/2", "2 and a half"), number words ("two hundred
/// and fifty", "a thousand"), fractions ("half", "a third", "three
/// quarters"). "a" alone is no number ("a little", "a glass").
pub fn number_at(tokens: &[String], at: usize) -> Option<Number> {
    let t = |k: usize| tokens.get(at + k).map(String::as_str);
    // "half", "halfway".
    if t(0) == Some("half") || t(0) == Some("halfway") {
        return Some(Number {
            value: 0.5,
            kind: NumberKind::Fraction,
            len: 1,
        });
    }
    // "a third", "a half", "an eighth" (no: only the denominators above).
    if matches!(t(0), Some("a" | "an")) {
        if let Some(d) = t(1).and_then(denominator) {
            return Some(Number {
                value: 1.0 / d,
                kind: NumberKind::Fraction,
                len: 2,
            });
        }
        if t(1).and_then(scale_word).is_some() || t(1) == Some("dozen") {
            let rest = number_at(tokens, at + 1)?;
            return Some(Number {
                len: rest.len + 1,
                ..rest
            });
        }
        return None;
    }
    if let Some((value, kind)) = t(0).and_then(digits) {
        let mut n = Number {
            value,
            kind,
            len: 1,
        };
        // "1 1/2": a whole number and a fraction.
        let whole = kind == NumberKind::Count && value.fract() == 0.0;
        if let (true, Some((f, NumberKind::Fraction))) = (whole, t(1).and_then(digits)) {
            n.value += f;
            n.len += 1;
        }
        // "2 and a half".
        if t(n.len) == Some("and")
            && matches!(t(n.len + 1), Some("a" | "one"))
            && t(n.len + 2) == Some("half")
        {
            n.value += 0.5;
            n.len += 3;
        }
        // "2 thirds".
        if let Some(d) = t(n.len).and_then(denominator) {
            if n.kind == NumberKind::Count && t(n.len) != Some("half") {
                n.value /= d;
                n.kind = NumberKind::Fraction;
                n.len += 1;
            }
        }
        // "2 hundred", "1.5 million".
        if let Some(s) = t(n.len).and_then(scale_word) {
            n.value *= s;
            n.len += 1;
        }
        return Some(n);
    }
    words_number(tokens, at)
}

/// Number words: a count ("two hundred and fifty"), optionally a fraction
/// of it ("two thirds") or a half added ("one and a half").
fn words_number(tokens: &[String], at: usize) -> Option<Number> {
    let t = |k: usize| tokens.get(at + k).map(String::as_str);
    let mut total = 0.0;
    let mut current = 0.0;
    let mut len = 0;
    let mut any = false;
    while let Some(w) = t(len) {
        if let Some(v) = unit_word(w) {
            current += v;
            any = true;
        } else if let Some(scale) = scale_word(w) {
            // "hundred" multiplies what came before it; "thousand" and up
            // close a group ("one thousand two hundred").
            if scale == 100.0 {
                current = current.max(1.0) * scale;
            } else {
                total += current.max(1.0) * scale;
                current = 0.0;
            }
            any = true;
        } else if !(w == "and" && any && t(len + 1).and_then(unit_word).is_some()) {
            break;
        }
        len += 1;
    }
    if !any {
        return None;
    }
    let mut n = Number {
        value: total + current,
        kind: NumberKind::Count,
        len,
    };
    if t(n.len) == Some("and")
        && matches!(t(n.len + 1), Some("a" | "one"))
        && t(n.len + 2) == Some("half")
    {
        n.value += 0.5;
        n.len += 3;
    } else if let Some(d) = t(n.len).and_then(denominator) {
        if t(n.len) != Some("half") {
            n.value /= d;
            n.kind = NumberKind::Fraction;
            n.len += 1;
        }
    }
    Some(n)
}

/// "minus", "negative" or a leading "-" before the number at `at`.
pub fn negative_word(t: &str) -> bool {
    matches!(t, "minus" | "negative")
}
