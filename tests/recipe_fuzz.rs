//! The recipe parser never panics: arbitrary text, and valid recipes with
//! random edits, give either a recipe or an error.

use std::path::Path;

use equifinal::recipe::LoadedRecipe;
use proptest::prelude::*;

// Link the plugins so their types are registered.
use equifinal::arm1dof as _;
use equifinal::solvers as _;

const TABLE2: &str = include_str!("../experiments/table2.toml");
const SMALL: &str = include_str!("data/small.toml");

fn parse(text: String) {
    let _ = LoadedRecipe::from_text(Path::new("fuzz.toml"), text);
}

/// Pieces that make edits land on interesting values.
const TOKENS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "1e308",
    "-0.0",
    "\"\"",
    "[]",
    "[[",
    "]",
    "=",
    "\n",
    "type",
    "\"arm1dof\"",
    "\"multi_start\"",
    "[solver.inner]",
    "{}",
    "#",
    "segments = 0",
    "starts = 0",
    "99999999999999999999",
    "true",
    "[study]",
    "parameters",
    "\"gear_ratio\"",
];

fn mutate(base: &str, edits: &[(usize, usize, usize)]) -> String {
    let mut s: Vec<char> = base.chars().collect();
    for &(kind, pos, tok) in edits {
        if s.is_empty() {
            break;
        }
        let p = pos % s.len();
        match kind % 3 {
            0 => {
                let end = (p + 1 + tok % 8).min(s.len());
                s.drain(p..end);
            }
            1 => {
                let t = TOKENS[tok % TOKENS.len()];
                s.splice(p..p, t.chars());
            }
            _ => {
                let t = TOKENS[tok % TOKENS.len()];
                let end = (p + t.len()).min(s.len());
                s.splice(p..end, t.chars());
            }
        }
    }
    s.into_iter().collect()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn arbitrary_text_does_not_panic(text in "\\PC{0,400}") {
        parse(text);
    }

    #[test]
    fn toml_shaped_text_does_not_panic(text in "([a-z_\\[\\]\\.]{1,12}( = )?(nan|inf|-?[0-9]{1,4}(\\.[0-9]+)?|\"[a-z_]{0,10}\"|\\[\\]|true)?\n){0,20}") {
        parse(text);
    }

    #[test]
    fn mutated_recipes_do_not_panic(
        which in 0usize..2,
        edits in proptest::collection::vec((0usize..3, 0usize..5000, 0usize..100), 1..6),
    ) {
        parse(mutate([TABLE2, SMALL][which], &edits));
    }
}

#[test]
fn the_bundled_recipes_are_valid() {
    for (name, text) in [("table2", TABLE2), ("small", SMALL)] {
        if let Err(e) = LoadedRecipe::from_text(Path::new(name), text.to_string()) {
            panic!("{name}: {e}");
        }
    }
}
