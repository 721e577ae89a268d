//! Two linked crates registering one `type` name: the command line refuses
//! to start and names it. This test binary registers a second `arm1dof`
//! plant next to the framework's own.

use equifinal::core::{Actuator, Joint, Outcome, Parameter, Plant, Signal, SimError, State, Task};
use serde::{Deserialize, Serialize};

/// A stand-in that claims the arm's name.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Impostor;

equifinal::core::register!(plant "arm1dof");

#[typetag::serde(name = "arm1dof")]
impl Plant for Impostor {
    fn joints(&self) -> Vec<Joint> {
        vec![Joint::new("joint", "rad")]
    }
    fn parameters(&self) -> Vec<Parameter> {
        vec![]
    }
    fn simulate(
        &self,
        _: &[f64],
        _: &dyn Actuator,
        _: &Signal,
        _: &Task,
    ) -> Result<Outcome, SimError> {
        Err(SimError::Unsupported("a stand-in".into()))
    }
    fn sample(
        &self,
        _: &[f64],
        _: &dyn Actuator,
        _: &Signal,
        _: &Task,
        _: &[f64],
    ) -> Result<Vec<State>, SimError> {
        Err(SimError::Unsupported("a stand-in".into()))
    }
    fn validate(&self) -> Result<(), equifinal::core::ValidationError> {
        Ok(())
    }
}

#[test]
fn a_doubly_registered_name_is_reported() {
    let found = equifinal::cli::duplicate_types();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        found[0].contains("plant type `arm1dof`"),
        "names the trait and the type: {}",
        found[0]
    );
    assert!(
        found[0].contains("`equifinal` and `equifinal-arm1dof`"),
        "names both crates: {}",
        found[0]
    );
}
