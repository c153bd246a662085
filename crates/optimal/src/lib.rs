//! Optimal control for motodyn: a sparse nonlinear program ([`Nlp`]) and its
//! solver, IPOPT (Wächter and Biegler, Math. Programming 106, 2006), the field's
//! default for direct transcriptions of optimal control problems.
//!
//! IPOPT is a system library, linked through its C interface wherever the build
//! finds it (`pkg-config ipopt`; Debian/Ubuntu: `apt-get install
//! coinor-libipopt-dev`; see build.rs). Without it everything builds and
//! [`solve`] returns [`OptimalError::NoSolver`], which says how to get it; the
//! `ipopt` feature makes the library required.
//!
//! ```no_run
//! # use motodyn_optimal::{Nlp, Eval, Options, solve};
//! /// min (x0 - 1)^2 + (x1 - 2)^2  s.t.  x0 + x1 = 1
//! struct Small;
//! impl Nlp for Small {
//!     fn num_variables(&self) -> usize { 2 }
//!     fn num_constraints(&self) -> usize { 1 }
//!     fn bounds(&self, l: &mut [f64], u: &mut [f64]) { l.fill(-1e20); u.fill(1e20) }
//!     fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) { l[0] = 1.0; u[0] = 1.0 }
//!     fn initial_point(&self, x: &mut [f64]) { x.fill(0.0) }
//!     fn objective(&mut self, x: &[f64], _: bool) -> Eval<f64> {
//!         Ok((x[0] - 1.0).powi(2) + (x[1] - 2.0).powi(2))
//!     }
//!     fn gradient(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Eval {
//!         g[0] = 2.0 * (x[0] - 1.0);
//!         g[1] = 2.0 * (x[1] - 2.0);
//!         Ok(())
//!     }
//!     fn constraints(&mut self, x: &[f64], _: bool, g: &mut [f64]) -> Eval {
//!         g[0] = x[0] + x[1];
//!         Ok(())
//!     }
//!     fn jacobian_structure(&self) -> Vec<(usize, usize)> { vec![(0, 0), (0, 1)] }
//!     fn jacobian_values(&mut self, _: &[f64], _: bool, v: &mut [f64]) -> Eval {
//!         v.fill(1.0);
//!         Ok(())
//!     }
//! }
//! let s = solve(&mut Small, &Options::default()).unwrap();
//! assert!((s.x[0] - 0.0).abs() < 1e-6 && (s.x[1] - 1.0).abs() < 1e-6);
//! ```

#[cfg(motodyn_ipopt)]
mod ipopt;
pub mod limit;
pub mod nlp;

pub use nlp::{Eval, EvalFailed, Nlp, OptionValue, Options, Solution, Status, optimality};

/// Why a solve gave no solution.
#[derive(Debug, thiserror::Error)]
pub enum OptimalError {
    /// Built without a solver.
    #[error(
        "motodyn was built without its NLP solver: install IPOPT (Debian/Ubuntu: \
         `sudo apt-get install coinor-libipopt-dev`) and build again: it is linked \
         wherever `pkg-config ipopt` finds it"
    )]
    NoSolver,
    /// The problem's data are wrong (sizes, bounds, sparsity, a NaN).
    #[error("the optimization problem is malformed: {0}")]
    BadProblem(String),
    /// The solver rejected an option.
    #[error(
        "IPOPT rejected the option `{name}` = `{value}` (unknown, or a value out of its range)"
    )]
    BadOption {
        /// The option's name.
        name: String,
        /// Its value, as given.
        value: String,
    },
    /// The solver stopped without a solution; the last iterate comes with it.
    #[error(
        "IPOPT stopped with status {} after {} iterations: KKT residual {:.2e}, largest \
         violation {:.2e}", .0.status.name(), .0.iterations, .0.kkt_residual, .0.max_violation
    )]
    NotSolved(Box<Solution>),
}

/// Checks what the solver would otherwise take silently: NaN, crossed bounds.
#[cfg_attr(not(motodyn_ipopt), allow(dead_code))]
pub(crate) fn check_problem(
    x_l: &[f64],
    x_u: &[f64],
    g_l: &[f64],
    g_u: &[f64],
    x0: &[f64],
) -> Result<(), OptimalError> {
    for (what, l, u) in [("variable", x_l, x_u), ("constraint", g_l, g_u)] {
        if let Some(i) = (0..l.len()).find(|&i| l[i].is_nan() || u[i].is_nan() || l[i] > u[i]) {
            return Err(OptimalError::BadProblem(format!(
                "{what} {i}: bounds [{}, {}]",
                l[i], u[i]
            )));
        }
    }
    if let Some(i) = x0.iter().position(|v| !v.is_finite()) {
        return Err(OptimalError::BadProblem(format!(
            "the initial point's entry {i} is {}",
            x0[i]
        )));
    }
    Ok(())
}

/// The IPOPT version this build links (`None` without the `ipopt` feature).
pub fn solver_version() -> Option<&'static str> {
    option_env!("MOTODYN_IPOPT_VERSION")
}

/// Solves `problem` from its initial point with IPOPT. A solve that ends without
/// a solution (an iteration limit, infeasibility, a failed restoration) is
/// [`OptimalError::NotSolved`] with its last iterate; a panic in a callback is
/// raised again here, after the solver has been freed.
pub fn solve<P: Nlp>(problem: &mut P, options: &Options) -> Result<Solution, OptimalError> {
    #[cfg(motodyn_ipopt)]
    {
        let s = ipopt::solve(problem, options)?;
        if s.status.solved() {
            Ok(s)
        } else {
            Err(OptimalError::NotSolved(Box::new(s)))
        }
    }
    #[cfg(not(motodyn_ipopt))]
    {
        let _ = (problem, options);
        Err(OptimalError::NoSolver)
    }
}
