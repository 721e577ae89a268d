//! `equifinal list`: what plugins are linked in.

use equifinal::core::{Actuator, Objective, Parameterisation, Plant, Solver};
use equifinal::recipe::registered;

/// Prints every registered `type` name, by trait.
pub fn print() {
    let kinds = [
        ("plant", registered::<dyn Plant>()),
        ("actuator", registered::<dyn Actuator>()),
        ("parameterisation", registered::<dyn Parameterisation>()),
        ("objective", registered::<dyn Objective>()),
        ("solver", registered::<dyn Solver>()),
    ];
    for (kind, names) in kinds {
        println!("{kind:<18} {}", names.join(", "));
    }
}
