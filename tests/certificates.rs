//! Every case of a `min_max` study records whether its search converged:
//! the first-order optimality measured afresh at the returned point, the
//! best start's status and how many starts reached the best value; the CLI
//! prints them and flags a best that one start alone found.

mod common;

use std::process::Command;

use common::TempDir;
use equifinal::core::Status;
use equifinal::recipe::Results;

#[test]
fn table2_cases_carry_certificates_that_say_what_the_search_reached() {
    let dir = TempDir::new("certificates");
    let o = Command::new(env!("CARGO_BIN_EXE_equifinal"))
        .args(["run", "experiments/table2.toml", "--out"])
        .arg(&*dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    let r = Results::read(&dir.join("table2.json")).unwrap();
    assert!(text.contains("convergence"), "{text}");
    for c in &r.cases {
        let k = c.certificate.as_ref().expect("a certificate");
        let best = &c.solver.starts[c.solver.best_start];
        assert_eq!(k.status, best.status, "{}", c.name);
        assert_eq!(k.starts, c.solver.starts.len());
        assert!(
            (1..=k.starts).contains(&k.agreeing_starts),
            "{}: {k:?}",
            c.name
        );
        assert!(k.stationarity.is_finite() && k.stationarity >= 0.0);
        // Gradient sampling includes the gradient at the point itself.
        assert!(
            k.sampled_stationarity <= k.stationarity,
            "{}: {k:?}",
            c.name
        );
        // The flag in the printed table is the certificate's.
        let line = text
            .lines()
            .skip_while(|l| !l.ends_with("convergence"))
            .find(|l| l.starts_with(&format!("{} ", c.name)))
            .unwrap();
        assert_eq!(line.contains("one start alone"), k.single_start(), "{line}");
        // SQP's own test: a converged best is stationary to its tolerance
        // as measured afresh.
        if k.status == Status::Converged {
            assert!(k.stationarity <= 1e-10, "{}: {k:?}", c.name);
        }
    }
    // What the book says (Reproducing the paper, "Did the search
    // converge?"): the two maximisers that hold a bound converge; the other
    // eight end at a kink, not stationary to SQP's tolerance; μc minimised
    // was found by one start alone.
    let converged: Vec<&str> = r
        .cases
        .iter()
        .filter(|c| c.certificate.as_ref().unwrap().status == Status::Converged)
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(
        converged,
        ["coulomb_friction/maximise", "torque_constant/maximise"]
    );
    for c in r
        .cases
        .iter()
        .filter(|c| !converged.contains(&c.name.as_str()))
    {
        let k = c.certificate.as_ref().unwrap();
        assert!(k.stationarity > 1e-10, "{}: {k:?}", c.name);
    }
    let mu_c = r.case("coulomb_friction/minimise").unwrap();
    assert!(mu_c.certificate.as_ref().unwrap().single_start());
    // Of the eight that stall, gradient sampling finds five stationary at a
    // kink (below 1e-5 where the smooth measure is above it); μt maximised
    // and J minimised are not, as the book's table lists (μc minimised is
    // at 1e-9 by both).
    let k = |name: &str| r.case(name).unwrap().certificate.clone().unwrap();
    for name in [
        "viscous_friction/minimise",
        "viscous_friction/maximise",
        "torque_friction/minimise",
        "inertia/maximise",
        "torque_constant/minimise",
    ] {
        let c = k(name);
        assert!(
            c.stationarity > 1e-6 && c.sampled_stationarity < 1e-5,
            "{name}: {c:?}"
        );
    }
    for name in ["torque_friction/maximise", "inertia/minimise"] {
        assert!(k(name).sampled_stationarity > 1e-5, "{name}");
    }
}
