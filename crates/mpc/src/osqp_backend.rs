//! A second backend on the same QPs: OSQP (operator splitting, first order), behind
//! the cargo feature `osqp` (osqp 0.6 bundles its linear solver and builds offline
//! with cmake; cmake 4 needs `CMAKE_POLICY_VERSION_MINIMUM=3.5`).
//!
//! [`OsqpMirror`] takes an [`MpcQp`]'s matrices in Clarabel's form and poses them to
//! OSQP as `l <= A z <= u` (equality rows `l = u = b`, the others `-1e30 <= A z <= b`:
//! OSQP wants large finite numbers, not infinities), then updates values in place each
//! step with the same sparsity, warm-started from its previous solution.

use crate::qp::MpcQp;
use motodyn_control::error::{ControlError, Result};
use std::time::Instant;

/// Outcome of one OSQP solve.
#[derive(Debug, Clone, PartialEq)]
pub struct OsqpOutcome {
    /// Whether OSQP reported `Solved`.
    pub solved: bool,
    /// Its status, as text.
    pub status: String,
    /// The first input (unscaled), if a solution was returned.
    pub u0: Option<Vec<f64>>,
    /// Wall time of the update and solve (s).
    pub time: f64,
    /// Iterations.
    pub iterations: u32,
}

/// OSQP on the same QP as an [`MpcQp`].
pub struct OsqpMirror {
    problem: osqp::Problem,
    lower: Vec<f64>,
    upper: Vec<f64>,
}

impl std::fmt::Debug for OsqpMirror {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OsqpMirror")
            .field("rows", &self.lower.len())
            .finish()
    }
}

fn csc(m: &clarabel::algebra::CscMatrix<f64>) -> osqp::CscMatrix<'static> {
    osqp::CscMatrix {
        nrows: m.m,
        ncols: m.n,
        indptr: m.colptr.clone().into(),
        indices: m.rowval.clone().into(),
        data: m.nzval.clone().into(),
    }
}

fn bounds(b: &[f64], n_eq: usize, lower: &mut Vec<f64>, upper: &mut Vec<f64>) {
    lower.clear();
    upper.clear();
    for (k, v) in b.iter().enumerate() {
        lower.push(if k < n_eq { *v } else { -1e30 });
        upper.push(*v);
    }
}

impl OsqpMirror {
    /// Pose `qp`'s current problem to OSQP (tolerances 1e-6, polishing on).
    ///
    /// # Errors
    /// OSQP refusing the setup.
    pub fn new(qp: &MpcQp) -> Result<Self> {
        let m = qp.matrices();
        let (mut lower, mut upper) = (Vec::new(), Vec::new());
        bounds(&m.b, m.n_eq, &mut lower, &mut upper);
        let settings = osqp::Settings::default()
            .verbose(false)
            .eps_abs(1e-6)
            .eps_rel(1e-6)
            .polish(true)
            .warm_start(true);
        let problem = osqp::Problem::new(csc(&m.p), &m.q, csc(&m.a), &lower, &upper, &settings)
            .map_err(|e| ControlError::Solver(format!("OSQP setup: {e:?}")))?;
        Ok(Self {
            problem,
            lower,
            upper,
        })
    }

    /// Update to `qp`'s current values and solve.
    pub fn solve(&mut self, qp: &MpcQp) -> OsqpOutcome {
        let m = qp.matrices();
        let start = Instant::now();
        bounds(&m.b, m.n_eq, &mut self.lower, &mut self.upper);
        self.problem.update_P_A(csc(&m.p), csc(&m.a));
        self.problem.update_lin_cost(&m.q);
        self.problem.update_bounds(&self.lower, &self.upper);
        let status = self.problem.solve();
        let time = start.elapsed().as_secs_f64();
        let iterations = status.iter();
        let (solved, name, x): (bool, &str, Option<Vec<f64>>) = match &status {
            osqp::Status::Solved(s) => (true, "Solved", Some(s.x().to_vec())),
            osqp::Status::SolvedInaccurate(s) => (false, "SolvedInaccurate", Some(s.x().to_vec())),
            osqp::Status::MaxIterationsReached(s) => {
                (false, "MaxIterationsReached", Some(s.x().to_vec()))
            }
            osqp::Status::TimeLimitReached(s) => (false, "TimeLimitReached", Some(s.x().to_vec())),
            osqp::Status::PrimalInfeasible(_) | osqp::Status::PrimalInfeasibleInaccurate(_) => {
                (false, "PrimalInfeasible", None)
            }
            osqp::Status::DualInfeasible(_) | osqp::Status::DualInfeasibleInaccurate(_) => {
                (false, "DualInfeasible", None)
            }
            _ => (false, "Failed", None),
        };
        OsqpOutcome {
            solved,
            status: name.to_string(),
            u0: x.map(|x| qp.first_input(&x)),
            time,
            iterations,
        }
    }
}
