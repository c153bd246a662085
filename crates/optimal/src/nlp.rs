//! A sparse nonlinear program (NLP), the form IPOPT solves:
//!
//! ```text
//! minimize f(x) over x in R^n   subject to   g_l <= g(x) <= g_u,   x_l <= x <= x_u
//! ```
//!
//! with the gradient of `f`, the Jacobian of `g` as triplets (its structure once,
//! its values at each point), and optionally the lower triangle of the Hessian of
//! the Lagrangian `sigma f(x) + lambda' g(x)`; without it the solver builds a
//! quasi-Newton (limited-memory BFGS) approximation. An equality is `g_l = g_u`; a
//! bound of magnitude 1e19 or more is none.

/// What an evaluation callback says when it cannot evaluate at `x` (for example a
/// simulation that diverges there): the solver then shortens its step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EvalFailed;

/// The result of an evaluation callback.
pub type Eval<T = ()> = Result<T, EvalFailed>;

/// A nonlinear program. `new_x` is true when `x` differs from the point of the
/// previous call of any callback: a problem may cache what it computed there.
pub trait Nlp {
    /// The number of variables `n`.
    fn num_variables(&self) -> usize;
    /// The number of constraints `m`.
    fn num_constraints(&self) -> usize;
    /// The variables' bounds (`x_l`, `x_u`, each of length `n`).
    fn bounds(&self, x_l: &mut [f64], x_u: &mut [f64]);
    /// The constraints' bounds (`g_l`, `g_u`, each of length `m`).
    fn constraint_bounds(&self, g_l: &mut [f64], g_u: &mut [f64]);
    /// The starting point.
    fn initial_point(&self, x: &mut [f64]);
    /// `f(x)`.
    fn objective(&mut self, x: &[f64], new_x: bool) -> Eval<f64>;
    /// The gradient of `f` at `x`.
    fn gradient(&mut self, x: &[f64], new_x: bool, grad: &mut [f64]) -> Eval;
    /// `g(x)`.
    fn constraints(&mut self, x: &[f64], new_x: bool, g: &mut [f64]) -> Eval;
    /// The Jacobian's nonzeros, (row, column), zero-based. Called once.
    fn jacobian_structure(&self) -> Vec<(usize, usize)>;
    /// The Jacobian's values at `x`, in the order of [`Nlp::jacobian_structure`].
    fn jacobian_values(&mut self, x: &[f64], new_x: bool, values: &mut [f64]) -> Eval;
    /// Multipliers to start from, `(lambda, z_l, z_u)` (lengths `m`, `n`, `n`),
    /// as a previous solve of a nearby problem left them: the solver then warm
    /// starts (IPOPT's `warm_start_init_point`, a small barrier parameter).
    /// `None` (the default): a cold start.
    fn initial_multipliers(&self) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
        None
    }
    /// The Hessian of the Lagrangian's nonzeros in its lower triangle (row >=
    /// column), or `None` for a quasi-Newton approximation (the default).
    fn hessian_structure(&self) -> Option<Vec<(usize, usize)>> {
        None
    }
    /// The values of `sigma * H_f(x) + sum_i lambda_i H_gi(x)` in the order of
    /// [`Nlp::hessian_structure`]. Called only if that gives a structure.
    fn hessian_values(
        &mut self,
        _x: &[f64],
        _new_x: bool,
        _sigma: f64,
        _lambda: &[f64],
        _values: &mut [f64],
    ) -> Eval {
        Err(EvalFailed)
    }
}

/// A solver option beyond those of [`Options`], by IPOPT's name.
#[derive(Debug, Clone, PartialEq)]
pub enum OptionValue {
    /// A string option (`mu_strategy = adaptive`).
    Str(String),
    /// A number (`acceptable_tol = 1e-6`).
    Num(f64),
    /// An integer (`limited_memory_max_history = 12`).
    Int(i32),
}

/// The solver's settings.
#[derive(Debug, Clone, PartialEq)]
pub struct Options {
    /// Convergence tolerance on the scaled KKT error (IPOPT `tol`).
    pub tol: f64,
    /// The largest constraint violation accepted at convergence (`constr_viol_tol`).
    pub constr_viol_tol: f64,
    /// Iteration limit (`max_iter`).
    pub max_iter: usize,
    /// The solver's own printout, 0 (none) to 12 (`print_level`).
    pub print_level: i32,
    /// Anything else, by IPOPT's option name.
    pub extra: Vec<(String, OptionValue)>,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            tol: 1e-8,
            constr_viol_tol: 1e-8,
            max_iter: 3000,
            print_level: 0,
            extra: Vec::new(),
        }
    }
}

/// How a solve ended (IPOPT's `ApplicationReturnStatus`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Status {
    /// The KKT conditions hold to `tol`.
    Solved,
    /// They hold to IPOPT's acceptable level only.
    SolvedToAcceptableLevel,
    /// The constraints cannot be met (locally).
    InfeasibleProblemDetected,
    /// The steps became too small to make progress.
    SearchDirectionBecomesTooSmall,
    /// The iterates diverge (an unbounded problem, or bad scaling).
    DivergingIterates,
    /// A callback asked to stop (here: a panic in a callback).
    UserRequestedStop,
    /// A feasible point was found (only with an option asking for that).
    FeasiblePointFound,
    /// `max_iter` reached.
    MaximumIterationsExceeded,
    /// The feasibility restoration phase failed.
    RestorationFailed,
    /// The linear solver failed on the step.
    ErrorInStepComputation,
    /// The CPU time limit reached.
    MaximumCpuTimeExceeded,
    /// The wall time limit reached.
    MaximumWallTimeExceeded,
    /// Fewer variables than equalities.
    NotEnoughDegreesOfFreedom,
    /// The problem's data are inconsistent.
    InvalidProblemDefinition,
    /// An option was rejected.
    InvalidOption,
    /// A callback returned NaN or infinity where it said it succeeded.
    InvalidNumberDetected,
    /// Anything else (an exception, memory), with IPOPT's code.
    Other(i32),
}

impl Status {
    /// From IPOPT's return code.
    pub fn from_code(code: i32) -> Self {
        match code {
            0 => Self::Solved,
            1 => Self::SolvedToAcceptableLevel,
            2 => Self::InfeasibleProblemDetected,
            3 => Self::SearchDirectionBecomesTooSmall,
            4 => Self::DivergingIterates,
            5 => Self::UserRequestedStop,
            6 => Self::FeasiblePointFound,
            -1 => Self::MaximumIterationsExceeded,
            -2 => Self::RestorationFailed,
            -3 => Self::ErrorInStepComputation,
            -4 => Self::MaximumCpuTimeExceeded,
            -5 => Self::MaximumWallTimeExceeded,
            -10 => Self::NotEnoughDegreesOfFreedom,
            -11 => Self::InvalidProblemDefinition,
            -12 => Self::InvalidOption,
            -13 => Self::InvalidNumberDetected,
            c => Self::Other(c),
        }
    }

    /// Whether the point is a solution (to `tol`, or to the acceptable level).
    pub fn solved(self) -> bool {
        matches!(self, Self::Solved | Self::SolvedToAcceptableLevel)
    }

    /// A short name for files and tables (`solved`, `maximum_iterations_exceeded`).
    pub fn name(self) -> String {
        let s = format!("{self:?}");
        let mut out = String::new();
        for (i, c) in s.chars().enumerate() {
            if c.is_ascii_uppercase() {
                if i > 0 {
                    out.push('_');
                }
                out.push(c.to_ascii_lowercase());
            } else if c.is_ascii_alphanumeric() {
                out.push(c);
            } else if c == '(' {
                out.push('_');
            }
        }
        out
    }
}

/// A solve's result: the point, its multipliers and how far it is from optimal.
#[derive(Debug, Clone, PartialEq)]
pub struct Solution {
    /// How it ended.
    pub status: Status,
    /// The point.
    pub x: Vec<f64>,
    /// `f(x)`.
    pub objective: f64,
    /// `g(x)`.
    pub g: Vec<f64>,
    /// The constraints' multipliers (`lambda`, Lagrangian `f + lambda' g`).
    pub lambda: Vec<f64>,
    /// The lower bounds' multipliers (>= 0).
    pub z_l: Vec<f64>,
    /// The upper bounds' multipliers (>= 0).
    pub z_u: Vec<f64>,
    /// Iterations made.
    pub iterations: usize,
    /// The KKT residual, unscaled: the largest entry of the Lagrangian's gradient
    /// `grad f + J' lambda - z_l + z_u` at the point, over the variables that are
    /// not fixed (NaN if it could not be evaluated there).
    pub kkt_residual: f64,
    /// The largest violation of a constraint or a bound at the point.
    pub max_violation: f64,
    /// Wall time of the solve (s).
    pub solve_s: f64,
}

/// The unscaled KKT residual and the largest violation at a point, from the
/// problem's own callbacks (the solver's figures are of its scaled problem).
pub fn optimality<P: Nlp + ?Sized>(
    problem: &mut P,
    x: &[f64],
    lambda: &[f64],
    z_l: &[f64],
    z_u: &[f64],
) -> (f64, f64, Vec<f64>) {
    let (n, m) = (problem.num_variables(), problem.num_constraints());
    let mut g = vec![f64::NAN; m];
    let mut grad = vec![0.0; n];
    let (mut x_l, mut x_u, mut g_l, mut g_u) =
        (vec![0.0; n], vec![0.0; n], vec![0.0; m], vec![0.0; m]);
    problem.bounds(&mut x_l, &mut x_u);
    problem.constraint_bounds(&mut g_l, &mut g_u);
    let structure = problem.jacobian_structure();
    let mut values = vec![0.0; structure.len()];
    let evaluated = problem.constraints(x, true, &mut g).is_ok()
        && problem.gradient(x, false, &mut grad).is_ok()
        && problem.jacobian_values(x, false, &mut values).is_ok();
    let mut violation: f64 = 0.0;
    for i in 0..n {
        violation = violation.max(x_l[i] - x[i]).max(x[i] - x_u[i]);
    }
    for j in 0..m {
        violation = violation.max(g_l[j] - g[j]).max(g[j] - g_u[j]);
        if g[j].is_nan() {
            violation = f64::NAN;
        }
    }
    if !evaluated {
        return (f64::NAN, violation, g);
    }
    let mut r: Vec<f64> = (0..n).map(|i| grad[i] - z_l[i] + z_u[i]).collect();
    for (&(row, col), v) in structure.iter().zip(&values) {
        r[col] += v * lambda[row];
    }
    // A fixed variable (equal bounds) is not a variable to IPOPT (its
    // `fixed_variable_treatment`, `make_parameter`): no multiplier comes back
    // for its bounds, and its row of the Lagrangian's gradient is not a condition.
    let kkt = (0..n)
        .filter(|&i| x_l[i] < x_u[i])
        .map(|i| r[i])
        .fold(0.0_f64, |a, v| {
            if a.is_nan() || v.is_nan() {
                f64::NAN
            } else {
                a.max(v.abs())
            }
        });
    (kkt, violation, g)
}
