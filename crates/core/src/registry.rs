//! Which `type` names the linked crates register, and which crate each
//! came from.
//!
//! typetag keeps its own table of names but offers no way to list it, so
//! every plugin type also declares itself here, beside its
//! `#[typetag::serde(name = "...")]` impl:
//!
//! ```ignore
//! equifinal_core::register!(plant "sliding_mass");
//!
//! #[typetag::serde(name = "sliding_mass")]
//! impl Plant for SlidingMass { /* ... */ }
//! ```
//!
//! `equifinal list` prints [`names`], and the command line refuses to start
//! when [`duplicates`] finds one name registered by two crates.

#[doc(hidden)]
pub use inventory;

/// The trait kinds a plugin type can implement, in the order `equifinal
/// list` prints them.
pub const KINDS: [&str; 7] = [
    "plant",
    "actuator",
    "parameterisation",
    "objective",
    "solver",
    "search",
    "study",
];

/// One registered `type` name: made by [`register!`](crate::register), collected at link time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Registration {
    /// The trait: one of [`KINDS`].
    pub kind: &'static str,
    /// The `type` name a recipe uses.
    pub name: &'static str,
    /// The package that registered it (its `CARGO_PKG_NAME`).
    pub krate: &'static str,
}

inventory::collect!(Registration);

/// Registers a plugin type's name for `equifinal list` and the duplicate
/// check; write it beside the type's `#[typetag::serde(name = "...")]` impl,
/// with the same name:
///
/// ```ignore
/// equifinal_core::register!(plant "arm1dof");
/// equifinal_core::register!(actuator "current");
/// equifinal_core::register!(parameterisation "spline");
/// equifinal_core::register!(objective "rms");
/// equifinal_core::register!(solver "sqp");
/// equifinal_core::register!(search "multi_start");
/// equifinal_core::register!(study "min_max");
/// ```
///
/// The kind is one of those seven words (anything else does not compile);
/// the crate is the invoking package's name.
#[macro_export]
macro_rules! register {
    (plant $name:literal) => {
        $crate::register!(@ "plant", $name);
    };
    (actuator $name:literal) => {
        $crate::register!(@ "actuator", $name);
    };
    (parameterisation $name:literal) => {
        $crate::register!(@ "parameterisation", $name);
    };
    (objective $name:literal) => {
        $crate::register!(@ "objective", $name);
    };
    (solver $name:literal) => {
        $crate::register!(@ "solver", $name);
    };
    (search $name:literal) => {
        $crate::register!(@ "search", $name);
    };
    (study $name:literal) => {
        $crate::register!(@ "study", $name);
    };
    (@ $kind:literal, $name:literal) => {
        $crate::registry::inventory::submit! {
            $crate::registry::Registration {
                kind: $kind,
                name: $name,
                krate: env!("CARGO_PKG_NAME"),
            }
        }
    };
}

/// Every registration linked into this program, sorted by kind, name and crate.
pub fn all() -> Vec<Registration> {
    let mut out: Vec<Registration> = inventory::iter::<Registration>().copied().collect();
    out.sort();
    out
}

/// The names registered for `kind` (one of [`KINDS`]), sorted, each once.
pub fn names(kind: &str) -> Vec<&'static str> {
    let mut out: Vec<&'static str> = all()
        .into_iter()
        .filter(|r| r.kind == kind)
        .map(|r| r.name)
        .collect();
    out.dedup();
    out
}

/// A name registered more than once for one kind.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Duplicate {
    /// The trait: one of [`KINDS`].
    pub kind: &'static str,
    /// The `type` name.
    pub name: &'static str,
    /// Every crate that registered it, sorted (a crate that registers it
    /// twice appears twice).
    pub crates: Vec<&'static str>,
}

/// Every name registered more than once for the same kind, with the crates
/// that registered it, sorted by kind and name.
pub fn duplicates() -> Vec<Duplicate> {
    let mut out: Vec<Duplicate> = vec![];
    for r in all() {
        match out.last_mut() {
            Some(d) if d.kind == r.kind && d.name == r.name => d.crates.push(r.krate),
            _ => out.push(Duplicate {
                kind: r.kind,
                name: r.name,
                crates: vec![r.krate],
            }),
        }
    }
    out.retain(|d| d.crates.len() > 1);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_core_types_are_registered_once_each() {
        assert_eq!(names("actuator"), ["current", "voltage"]);
        assert_eq!(names("parameterisation"), ["piecewise_constant", "spline"]);
        assert_eq!(
            names("objective"),
            [
                "effort",
                "effort_penalty",
                "expected",
                "first_order",
                "multi_parameter",
                "range_rms",
                "rms",
                "worst_case"
            ]
        );
        assert!(names("plant").is_empty());
        assert!(duplicates().is_empty());
        assert!(all().iter().all(|r| r.krate == "equifinal-core"));
        assert!(all().iter().all(|r| KINDS.contains(&r.kind)));
    }
}
