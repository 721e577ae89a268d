//! The study: which parameters to vary, in which directions.

use equifinal_core::Direction;
use serde::{Deserialize, Serialize};

/// One entry of `study.parameters`: a single parameter, or several varied
/// together (for the `multi_parameter` objective).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ParameterGroup {
    /// One parameter, by name.
    One(String),
    /// Several parameters varied at once.
    Together(Vec<String>),
}

impl ParameterGroup {
    /// The parameter names in this group.
    pub fn names(&self) -> Vec<&str> {
        match self {
            ParameterGroup::One(n) => vec![n.as_str()],
            ParameterGroup::Together(v) => v.iter().map(String::as_str).collect(),
        }
    }

    /// The group's label in tables and case names: names joined by `+`.
    pub fn label(&self) -> String {
        self.names().join("+")
    }
}

/// Which parameters a recipe varies and which way it drives the objective.
///
/// Every group is studied in every direction; each pair is one case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Study {
    /// Parameter groups, e.g. `["coulomb_friction", "inertia"]` or
    /// `[["coulomb_friction", "viscous_friction"]]`.
    pub parameters: Vec<ParameterGroup>,
    /// Directions (default both: `["minimise", "maximise"]`).
    #[serde(default = "both_directions")]
    pub directions: Vec<Direction>,
}

fn both_directions() -> Vec<Direction> {
    vec![Direction::Minimise, Direction::Maximise]
}

/// One case of a study: a parameter group and a direction.
#[derive(Debug, Clone, PartialEq)]
pub struct Case {
    /// `label/direction`, e.g. `coulomb_friction/minimise`.
    pub name: String,
    /// The parameter group.
    pub group: ParameterGroup,
    /// The direction.
    pub direction: Direction,
}

/// The word a direction is written as in recipes and case names.
pub fn direction_word(d: Direction) -> &'static str {
    match d {
        Direction::Minimise => "minimise",
        Direction::Maximise => "maximise",
    }
}

impl Study {
    /// The cases, group by group, each group in the listed directions.
    pub fn cases(&self) -> Vec<Case> {
        self.parameters
            .iter()
            .flat_map(|g| {
                self.directions.iter().map(move |&d| Case {
                    name: format!("{}/{}", g.label(), direction_word(d)),
                    group: g.clone(),
                    direction: d,
                })
            })
            .collect()
    }
}
