//! The NLP solver, checked: a linear-quadratic problem against the finite-horizon
//! Riccati solution, the multipliers' signs, and every way a solve can go wrong
//! (an iteration limit, a rejected option, a bad problem, a failed evaluation, a
//! panic in a callback); the limit's transcription (its derivatives, a controller's
//! run as a point of it). Without the `ipopt` feature: the error that says how to
//! get the solver.

#[cfg(motodyn_ipopt)]
mod ipopt;
mod limit;
#[cfg(motodyn_ipopt)]
mod lq;

/// The test command (scripts/test.sh) installs IPOPT and sets
/// `MOTODYN_REQUIRE_IPOPT`: there the solver's tests must have run.
#[test]
fn the_solver_is_linked_where_the_test_command_requires_it() {
    if std::env::var_os("MOTODYN_REQUIRE_IPOPT").is_some() {
        assert!(
            motodyn_optimal::solver_version().is_some(),
            "MOTODYN_REQUIRE_IPOPT is set but this build has no IPOPT"
        );
    }
    assert_eq!(
        motodyn_optimal::solver_version().is_some(),
        cfg!(motodyn_ipopt)
    );
}

#[cfg(not(motodyn_ipopt))]
#[test]
fn without_the_solver_a_solve_says_how_to_get_it() {
    use motodyn_optimal::*;
    struct Nothing;
    impl Nlp for Nothing {
        fn num_variables(&self) -> usize {
            1
        }
        fn num_constraints(&self) -> usize {
            0
        }
        fn bounds(&self, _: &mut [f64], _: &mut [f64]) {}
        fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
        fn initial_point(&self, _: &mut [f64]) {}
        fn objective(&mut self, _: &[f64], _: bool) -> Eval<f64> {
            Ok(0.0)
        }
        fn gradient(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Eval {
            Ok(())
        }
        fn constraints(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Eval {
            Ok(())
        }
        fn jacobian_structure(&self) -> Vec<(usize, usize)> {
            vec![]
        }
        fn jacobian_values(&mut self, _: &[f64], _: bool, _: &mut [f64]) -> Eval {
            Ok(())
        }
    }
    let e = solve(&mut Nothing, &Options::default()).unwrap_err();
    assert!(matches!(e, OptimalError::NoSolver));
    let msg = e.to_string();
    assert!(
        msg.contains("coinor-libipopt-dev") && msg.contains("pkg-config ipopt"),
        "{msg}"
    );
    assert!(solver_version().is_none());
}
