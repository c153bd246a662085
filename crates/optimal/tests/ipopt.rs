//! The binding itself: multipliers with IPOPT's signs, bounds, and each way a
//! solve goes wrong, as a typed error and never a crash.

use motodyn_optimal::{Eval, EvalFailed, Nlp, OptimalError, OptionValue, Options, Status, solve};

/// min (x - c)' (x - c) over R^2, with bounds and one linear constraint
/// `g_l <= w' x <= g_u`; `fail_from`: the objective cannot be evaluated when x0
/// is at least that.
#[derive(Clone)]
struct Quadratic {
    c: [f64; 2],
    x_l: [f64; 2],
    x_u: [f64; 2],
    w: [f64; 2],
    g: (f64, f64),
    start: [f64; 2],
    fail_from: f64,
    panic: bool,
    warm: Option<(Vec<f64>, Vec<f64>, Vec<f64>)>,
}

impl Default for Quadratic {
    fn default() -> Self {
        Self {
            c: [0.0; 2],
            x_l: [-1e20; 2],
            x_u: [1e20; 2],
            w: [1.0, 1.0],
            g: (-1e20, 1e20),
            start: [0.0; 2],
            fail_from: f64::INFINITY,
            panic: false,
            warm: None,
        }
    }
}

impl Nlp for Quadratic {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        1
    }
    fn bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.copy_from_slice(&self.x_l);
        u.copy_from_slice(&self.x_u);
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        (l[0], u[0]) = self.g;
    }
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&self.start);
    }
    fn initial_multipliers(&self) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        self.warm.clone()
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Eval<f64> {
        if self.panic {
            panic!("the objective panics");
        }
        if x[0] >= self.fail_from {
            return Err(EvalFailed);
        }
        Ok((x[0] - self.c[0]).powi(2) + (x[1] - self.c[1]).powi(2))
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Eval {
        g[0] = 2.0 * (x[0] - self.c[0]);
        g[1] = 2.0 * (x[1] - self.c[1]);
        Ok(())
    }
    fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Eval {
        g[0] = self.w[0] * x[0] + self.w[1] * x[1];
        Ok(())
    }
    fn jacobian_structure(&self) -> Vec<(usize, usize)> {
        vec![(0, 0), (0, 1)]
    }
    fn jacobian_values(&mut self, _: &[f64], _: bool, v: &mut [f64]) -> Eval {
        v.copy_from_slice(&self.w);
        Ok(())
    }
    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        Some(vec![(0, 0), (1, 1)])
    }
    fn hessian_values(&mut self, _: &[f64], _: bool, sigma: f64, _: &[f64], v: &mut [f64]) -> Eval {
        v.fill(2.0 * sigma);
        Ok(())
    }
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

#[test]
fn active_bounds_and_constraints_have_multipliers_with_ipopts_signs() {
    // min (x-2)^2 + (y+1)^2, x <= 1, y >= 0: both bounds active, multipliers 2.
    let mut p = Quadratic {
        c: [2.0, -1.0],
        x_u: [1.0, 1e20],
        x_l: [-1e20, 0.0],
        ..Default::default()
    };
    let s = solve(&mut p, &Options::default()).unwrap();
    assert_eq!(s.status, Status::Solved);
    assert!(close(s.x[0], 1.0) && close(s.x[1], 0.0), "{:?}", s.x);
    assert!(
        close(s.z_u[0], 2.0) && close(s.z_l[1], 2.0),
        "z_l {:?} z_u {:?}",
        s.z_l,
        s.z_u
    );
    assert!(s.kkt_residual < 1e-7, "{}", s.kkt_residual);
    // min x^2 + y^2, x + y >= 1: (0.5, 0.5); grad f + lambda w = 0 gives lambda = -1.
    let mut p = Quadratic {
        g: (1.0, 1e20),
        ..Default::default()
    };
    let s = solve(&mut p, &Options::default()).unwrap();
    assert!(close(s.x[0], 0.5) && close(s.x[1], 0.5), "{:?}", s.x);
    assert!(close(s.lambda[0], -1.0), "lambda {:?}", s.lambda);
    assert!(s.kkt_residual < 1e-7 && s.max_violation < 1e-8);
    // An infeasible start is no obstacle; an equality holds to the tolerance.
    let mut p = Quadratic {
        c: [3.0, 0.0],
        g: (2.0, 2.0),
        start: [-5.0, 7.0],
        ..Default::default()
    };
    let s = solve(&mut p, &Options::default()).unwrap();
    assert!(close(s.x[0], 2.5) && close(s.x[1], -0.5), "{:?}", s.x);
    assert!((s.g[0] - 2.0).abs() < 1e-9);
    // A fixed variable is a parameter: the KKT residual leaves out its row.
    let mut p = Quadratic {
        c: [1.0, 1.0],
        x_l: [-1e20, 0.25],
        x_u: [1e20, 0.25],
        ..Default::default()
    };
    let s = solve(&mut p, &Options::default()).unwrap();
    assert!(close(s.x[0], 1.0) && s.x[1] == 0.25, "{:?}", s.x);
    assert!(s.kkt_residual < 1e-7, "{}", s.kkt_residual);
}

/// Rosenbrock's valley: many iterations from (-1.2, 1).
struct Rosenbrock;
impl Nlp for Rosenbrock {
    fn num_variables(&self) -> usize {
        2
    }
    fn num_constraints(&self) -> usize {
        0
    }
    fn bounds(&self, l: &mut [f64], u: &mut [f64]) {
        l.fill(-1e20);
        u.fill(1e20);
    }
    fn constraint_bounds(&self, _: &mut [f64], _: &mut [f64]) {}
    fn initial_point(&self, x: &mut [f64]) {
        x.copy_from_slice(&[-1.2, 1.0]);
    }
    fn objective(&mut self, x: &[f64], _: bool) -> Eval<f64> {
        Ok(100.0 * (x[1] - x[0] * x[0]).powi(2) + (1.0 - x[0]).powi(2))
    }
    fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Eval {
        g[0] = -400.0 * x[0] * (x[1] - x[0] * x[0]) - 2.0 * (1.0 - x[0]);
        g[1] = 200.0 * (x[1] - x[0] * x[0]);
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

/// A solve started from a solution and its multipliers (a warm start) stays
/// there in a few iterations; multipliers of the wrong sizes are not used.
#[test]
fn a_warm_start_from_a_solution_ends_there_at_once() {
    let mut p = Quadratic {
        c: [2.0, -1.0],
        x_u: [1.0, 1e20],
        x_l: [-1e20, 0.0],
        g: (-1e20, 0.5),
        start: [-3.0, 4.0],
        ..Default::default()
    };
    let cold = solve(&mut p, &Options::default()).unwrap();
    p.start = [cold.x[0], cold.x[1]];
    p.warm = Some((cold.lambda.clone(), cold.z_l.clone(), cold.z_u.clone()));
    let warm = solve(&mut p, &Options::default()).unwrap();
    assert!(
        close(warm.x[0], cold.x[0]) && close(warm.x[1], cold.x[1]),
        "{:?} {:?}",
        warm.x,
        cold.x
    );
    assert!(
        warm.iterations <= 3 && warm.iterations < cold.iterations,
        "warm {} cold {}",
        warm.iterations,
        cold.iterations
    );
    p.warm = Some((vec![0.0; 5], vec![], vec![]));
    let ignored = solve(&mut p, &Options::default()).unwrap();
    assert!(close(ignored.x[0], cold.x[0]));
}

#[test]
fn an_unconstrained_problem_with_a_quasi_newton_hessian_converges() {
    let s = solve(&mut Rosenbrock, &Options::default()).unwrap();
    assert!(close(s.x[0], 1.0) && close(s.x[1], 1.0), "{:?}", s.x);
    assert!(s.iterations > 10, "{}", s.iterations);
}

#[test]
fn the_iteration_limit_is_an_error_with_the_status_and_the_last_iterate() {
    let options = Options {
        max_iter: 3,
        ..Default::default()
    };
    let e = solve(&mut Rosenbrock, &options).unwrap_err();
    let OptimalError::NotSolved(s) = &e else {
        panic!("{e}")
    };
    assert_eq!(s.status, Status::MaximumIterationsExceeded);
    assert_eq!(s.iterations, 3);
    assert_ne!(s.x, vec![-1.2, 1.0]);
    let msg = e.to_string();
    assert!(
        msg.contains("maximum_iterations_exceeded") && msg.contains("after 3 iterations"),
        "{msg}"
    );
}

#[test]
fn a_rejected_option_is_named() {
    for (name, value) in [
        ("no_such_option", OptionValue::Num(1.0)),
        ("mu_strategy", OptionValue::Str("sideways".into())),
        ("tol", OptionValue::Num(-1.0)),
    ] {
        let options = Options {
            extra: vec![(name.into(), value)],
            ..Default::default()
        };
        let e = solve(&mut Quadratic::default(), &options).unwrap_err();
        assert!(
            matches!(&e, OptimalError::BadOption { name: n, .. } if n == name),
            "{name}: {e}"
        );
        assert!(e.to_string().contains(name));
    }
}

#[test]
fn a_malformed_problem_is_an_error_naming_what() {
    let crossed = Quadratic {
        x_l: [1.0, 0.0],
        x_u: [0.0, 1.0],
        ..Default::default()
    };
    let nan = Quadratic {
        g: (f64::NAN, 1.0),
        ..Default::default()
    };
    let start = Quadratic {
        start: [f64::NAN, 0.0],
        ..Default::default()
    };
    for (mut p, says) in [
        (crossed, "variable 0"),
        (nan, "constraint 0"),
        (start, "initial point"),
    ] {
        let e = solve(&mut p, &Options::default()).unwrap_err();
        assert!(
            matches!(e, OptimalError::BadProblem(_)) && e.to_string().contains(says),
            "{e}"
        );
    }
}

#[test]
fn an_evaluation_that_fails_shortens_the_step_and_one_that_always_fails_is_an_error() {
    // The optimum (1, 0) is reached although f cannot be evaluated past x = 1.5,
    // where a full step from (-4, 0) with a limited-memory Hessian would land.
    let mut p = Quadratic {
        c: [1.0, 0.0],
        start: [-4.0, 3.0],
        fail_from: 1.5,
        ..Default::default()
    };
    let options = Options {
        extra: vec![(
            "hessian_approximation".into(),
            OptionValue::Str("limited-memory".into()),
        )],
        ..Default::default()
    };
    let s = solve(&mut p, &options).unwrap();
    assert!(close(s.x[0], 1.0) && close(s.x[1], 0.0), "{:?}", s.x);
    let mut p = Quadratic {
        fail_from: -1e9,
        ..Default::default()
    };
    let e = solve(&mut p, &Options::default()).unwrap_err();
    assert!(matches!(e, OptimalError::NotSolved(_)), "{e}");
}

#[test]
fn a_panic_in_a_callback_reaches_the_caller_and_the_solver_still_works() {
    let mut p = Quadratic {
        panic: true,
        ..Default::default()
    };
    let caught = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
        solve(&mut p, &Options::default())
    }));
    let payload = caught.unwrap_err();
    assert_eq!(
        payload.downcast_ref::<&str>(),
        Some(&"the objective panics")
    );
    let s = solve(
        &mut Quadratic {
            c: [1.0, 2.0],
            ..Default::default()
        },
        &Options::default(),
    )
    .unwrap();
    assert!(close(s.x[0], 1.0) && close(s.x[1], 2.0));
}

#[test]
fn solves_on_parallel_threads_each_get_their_own_answer() {
    let answers: Vec<Vec<f64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..4)
            .map(|i| {
                scope.spawn(move || {
                    let mut p = Quadratic {
                        c: [i as f64, -(i as f64)],
                        ..Default::default()
                    };
                    solve(&mut p, &Options::default()).unwrap().x
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (i, x) in answers.iter().enumerate() {
        assert!(
            close(x[0], i as f64) && close(x[1], -(i as f64)),
            "{i}: {x:?}"
        );
    }
}
