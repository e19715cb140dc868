//! Bad input never panics: mutated model files, token soup and arbitrary text all give either a
//! model or an error with a sensible location.

use model_dsl::parse_model;
use proptest::prelude::*;

const MODELS: [&str; 3] = [
    include_str!("../models/spherical_pendulum.model"),
    include_str!("../models/spherical_pendulum_direct.model"),
    include_str!("../models/cart_pole.model"),
];

/// Fragments that are likely to break something interesting.
const PIECES: [&str; 40] = [
    "(",
    ")",
    "{",
    "}",
    "[",
    "]",
    ",",
    ";",
    ":",
    "^",
    "-",
    "->",
    "..",
    "..=",
    "*",
    "**",
    "/",
    "+",
    "=",
    ">",
    "<",
    "der(",
    "der(der(",
    "\"",
    "/*",
    "//",
    "0",
    "1e999",
    "2L",
    "x",
    "s",
    "let",
    "model",
    "body",
    "'",
    "#",
    "\u{e9}",
    "\u{2212}",
    "\n",
    "170141183460469231731687303715884105727",
];

#[derive(Clone, Debug)]
enum Mutation {
    Delete(usize, usize),
    Insert(usize, usize),
    DuplicateLine(usize),
    SwapLines(usize, usize),
}

fn apply(text: &str, mutations: &[Mutation]) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for m in mutations {
        match *m {
            Mutation::Delete(at, len) => {
                if !chars.is_empty() {
                    let at = at % chars.len();
                    let end = (at + len % 8 + 1).min(chars.len());
                    chars.drain(at..end);
                }
            }
            Mutation::Insert(at, piece) => {
                let at = at % (chars.len() + 1);
                let p: Vec<char> = PIECES[piece % PIECES.len()].chars().collect();
                chars.splice(at..at, p);
            }
            Mutation::DuplicateLine(l) | Mutation::SwapLines(l, _) => {
                let s: String = chars.iter().collect();
                let mut lines: Vec<&str> = s.lines().collect();
                if !lines.is_empty() {
                    let i = l % lines.len();
                    match *m {
                        Mutation::SwapLines(_, k) => {
                            let k = k % lines.len();
                            lines.swap(i, k);
                        }
                        _ => lines.insert(i, lines[i]),
                    }
                }
                chars = lines.join("\n").chars().collect();
            }
        }
    }
    chars.into_iter().collect()
}

fn mutation() -> impl Strategy<Value = Mutation> {
    prop_oneof![
        3 => (any::<usize>(), any::<usize>()).prop_map(|(a, l)| Mutation::Delete(a, l)),
        4 => (any::<usize>(), any::<usize>()).prop_map(|(a, p)| Mutation::Insert(a, p)),
        1 => any::<usize>().prop_map(Mutation::DuplicateLine),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapLines(a, b)),
    ]
}

/// Parses `text` and checks that an error's location is inside the text.
fn parse_checked(text: &str) -> Result<(), TestCaseError> {
    if let Err(e) = parse_model(text, "fuzz.model") {
        let shown = e.to_string();
        prop_assert!(!shown.is_empty());
        if let Some(l) = &e.location {
            let lines = text.split('\n').count();
            prop_assert!(
                l.line >= 1 && l.line <= lines,
                "line {} of {}: {}",
                l.line,
                lines,
                shown
            );
            prop_assert!(l.column >= 1);
        }
    }
    // Every parse adds its text to proc-macro2's per-thread source map; drop them.
    proc_macro2::extra::invalidate_current_thread_spans();
    Ok(())
}

/// A fixed seed, so that CI runs the same cases every time; `PROPTEST_RNG_SEED=<u64>` explores
/// others.
fn fixed_seed() -> proptest::test_runner::RngSeed {
    match proptest::test_runner::Config::default().rng_seed {
        proptest::test_runner::RngSeed::Random => {
            proptest::test_runner::RngSeed::Fixed(0x5eed_1996)
        }
        chosen => chosen,
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, failure_persistence: None, rng_seed: fixed_seed(), ..ProptestConfig::default() })]

    #[test]
    fn mutated_models_do_not_panic(which in 0usize..3, mutations in prop::collection::vec(mutation(), 1..5)) {
        let text = apply(MODELS[which], &mutations);
        parse_checked(&text)?;
    }

    #[test]
    fn token_soup_does_not_panic(pieces in prop::collection::vec(0usize..PIECES.len(), 0..60)) {
        let body: Vec<&str> = pieces.iter().map(|&i| PIECES[i]).collect();
        parse_checked(&format!("model m {{ {} }}", body.join(" ")))?;
        parse_checked(&body.join(""))?;
    }

    #[test]
    fn arbitrary_text_does_not_panic(text in any::<String>()) {
        parse_checked(&text)?;
    }
}
