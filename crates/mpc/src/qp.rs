//! The MPC quadratic program, built once and updated in place, in one of two forms
//! ([`QpForm`]) of the same problem.
//!
//! Cost: `sum_k (x_k - x_ref)' Q (x_k - x_ref) + sum_k sum_j w_j (g_j x_k - t_j)^2
//! + sum_k (u_k - u_ref)' R (u_k - u_ref) + sum_k (u_k - u_{k-1})' Rd (u_k - u_{k-1})
//! + sum_k (rho1 1's_k + rho2 s_k's_k)`, with `u_{-1}` the input applied last.
//!
//! Constraints, `A z + s = b` with Clarabel's cones:
//! - the dynamics `x_{k+1} = Ad x_k + Bd u_k + cd`, `x_0` given;
//! - inequalities (non-negative cone): `lo <= u_k <= hi`;
//!   `|u_k - u_{k-1}| <= rate` for inputs with a finite rate limit;
//!   soft rows `lo_j - s <= g_j x_k <= hi_j + s` (either side may be left out),
//!   `s >= 0`.
//!
//! **Sparse form.** Decision vector (scaled, `x = Sx x~`, `u = Su u~`), stage by
//! stage: `z = [u_0, x_1, s_1, u_1, x_2, s_2, ..]`, with `n_soft` slacks per step; the
//! dynamics are equality rows (zero cone). The KKT system is banded by stage.
//!
//! **Condensed form** (the default). The states are eliminated:
//! `x_k = Phi_k + sum_{l<k} Ad^(k-1-l) Bd u_l`, with `Phi_k` the free response from
//! `x_0`; `z = [u_0 .. u_{N-1}, s_1 .. s_N]`. The input Hessian is dense
//! (`N nu` square), each soft row of step `k` is dense in `u_0 .. u_{k-1}`, and there
//! are no equality rows. For the lowside MPC (14 states, 2 inputs, 10 steps, 3 soft
//! rows) that is 50 variables and 140 rows against 190 and 280, and Clarabel's LDL'
//! factorization, which dominated the step, costs a fraction. Condensing itself is a
//! few small dense products per step (`Ad^a Bd` for `a < N`, `G' W G`).
//!
//! Every row is divided by a scale (the state's for dynamics rows) so the KKT system
//! is well conditioned. The sparsity is fixed when the solver is built (dense blocks,
//! explicit zeros kept), and each step only overwrites values (`update_P`,
//! `update_q`, `update_A`, `update_b`): no allocation in the loop after setup,
//! presolve off.

// The assembly loops index several parallel arrays (values, scales, bounds) by the
// same state or input index: range loops are the clearest form here.
#![allow(clippy::needless_range_loop)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use motodyn_control::error::{ControlError, Result};
use nalgebra::{DMatrix, DVector};

/// Sizes and scales: fixed for the life of a solver.
#[derive(Debug, Clone, PartialEq)]
pub struct QpShape {
    /// States.
    pub nx: usize,
    /// Inputs.
    pub nu: usize,
    /// Horizon (steps).
    pub n: usize,
    /// Soft rows per step.
    pub n_soft: usize,
    /// Output costs per step.
    pub n_out: usize,
    /// Which inputs have a rate limit.
    pub rate_limited: Vec<bool>,
    /// Per soft row, the states its gradient may depend on (the pattern).
    pub soft_masks: Vec<Vec<bool>>,
    /// Per soft row, which sides are bounded: `(lower, upper)`.
    pub soft_sides: Vec<(bool, bool)>,
    /// Per output cost, the states its gradient may depend on.
    pub output_masks: Vec<Vec<bool>>,
    /// States with a (diagonal) weight.
    pub weighted: Vec<bool>,
    /// Typical size of each state.
    pub x_scale: Vec<f64>,
    /// Typical size of each input.
    pub u_scale: Vec<f64>,
    /// Clarabel's gap and feasibility tolerances (its KKT-ratio tolerance is
    /// `max(tol, 1e-6)`).
    pub tol: f64,
    /// Iterative refinement of Clarabel's KKT solves (up to 2 passes).
    pub refine: bool,
    /// Sparse (states kept) or condensed (states eliminated).
    pub form: QpForm,
}

pub use motodyn_control::settings::QpForm;

/// A soft constraint row on the state: `lo <= g x <= hi`, relaxed by a slack.
#[derive(Debug, Clone, PartialEq)]
pub struct SoftRow {
    /// Gradient over the states.
    pub g: Vec<f64>,
    /// Lower bound.
    pub lo: f64,
    /// Upper bound.
    pub hi: f64,
    /// Typical size of `g x` (row scaling).
    pub scale: f64,
}

/// An output cost `w (g x - target)^2`.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputCost {
    /// Gradient over the states.
    pub g: Vec<f64>,
    /// Target.
    pub target: f64,
    /// Weight.
    pub weight: f64,
}

/// Values of one step's QP.
#[derive(Debug, Clone, PartialEq)]
pub struct QpData {
    /// `x+ = Ad x + Bd u + cd`.
    pub ad: DMatrix<f64>,
    /// Input matrix.
    pub bd: DMatrix<f64>,
    /// Affine term.
    pub cd: DVector<f64>,
    /// Current state.
    pub x0: DVector<f64>,
    /// State weights (diagonal).
    pub q: Vec<f64>,
    /// State reference.
    pub x_ref: Vec<f64>,
    /// Output costs (`n_out`).
    pub outputs: Vec<OutputCost>,
    /// Input weights (diagonal).
    pub r: Vec<f64>,
    /// Input reference.
    pub u_ref: Vec<f64>,
    /// Input-rate weights (diagonal).
    pub rd: Vec<f64>,
    /// The input applied last (`u_{-1}`).
    pub u_prev: Vec<f64>,
    /// Input lower bounds.
    pub u_lo: Vec<f64>,
    /// Input upper bounds.
    pub u_hi: Vec<f64>,
    /// Rate limits per step (for the rate-limited inputs).
    pub rate: Vec<f64>,
    /// Soft rows (`n_soft`), the same for every step.
    pub soft: Vec<SoftRow>,
    /// Linear slack penalty.
    pub rho1: f64,
    /// Quadratic slack penalty.
    pub rho2: f64,
}

/// A QP in Clarabel's form, `min 1/2 z'Pz + q'z, A z + s = b`, `s` in
/// `{0}^n_eq x R+^(m - n_eq)`.
#[derive(Debug, Clone)]
pub struct QpMatrices {
    /// Upper triangle of P.
    pub p: CscMatrix<f64>,
    /// Linear cost.
    pub q: Vec<f64>,
    /// Constraint matrix.
    pub a: CscMatrix<f64>,
    /// Right-hand side.
    pub b: Vec<f64>,
    /// Leading equality rows.
    pub n_eq: usize,
}

/// The solution of one QP.
#[derive(Debug, Clone, PartialEq)]
pub struct QpSolution {
    /// Solver status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
    /// Planned inputs `u_0 .. u_{N-1}` (unscaled).
    pub u: Vec<Vec<f64>>,
    /// Predicted states `x_1 .. x_N` (unscaled).
    pub x: Vec<Vec<f64>>,
    /// Slacks per step.
    pub slack: Vec<Vec<f64>>,
}

impl QpSolution {
    /// A usable solution.
    pub fn ok(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// A list of (row, col) slots in a fixed order and their position in CSC storage.
struct Pattern {
    rows: usize,
    cols: usize,
    entries: Vec<(usize, usize)>,
    /// Position of entry k in the CSC value array.
    slot: Vec<usize>,
}

impl Pattern {
    fn new(rows: usize, cols: usize, entries: Vec<(usize, usize)>) -> Self {
        let mut order: Vec<usize> = (0..entries.len()).collect();
        order.sort_by_key(|&k| (entries[k].1, entries[k].0));
        let mut slot = vec![0; entries.len()];
        for (pos, &k) in order.iter().enumerate() {
            slot[k] = pos;
        }
        Self {
            rows,
            cols,
            entries,
            slot,
        }
    }

    fn csc(&self, values: &[f64]) -> CscMatrix<f64> {
        let mut nz = vec![0.0; values.len()];
        self.scatter(values, &mut nz);
        let mut colptr = vec![0usize; self.cols + 1];
        for &(_, c) in &self.entries {
            colptr[c + 1] += 1;
        }
        for c in 0..self.cols {
            colptr[c + 1] += colptr[c];
        }
        let mut rowval = vec![0usize; self.entries.len()];
        for (k, &(r, _)) in self.entries.iter().enumerate() {
            rowval[self.slot[k]] = r;
        }
        CscMatrix::new(self.rows, self.cols, colptr, rowval, nz)
    }

    fn scatter(&self, values: &[f64], nz: &mut [f64]) {
        for (k, v) in values.iter().enumerate() {
            nz[self.slot[k]] = *v;
        }
    }
}

/// Index helpers for the decision vector.
#[derive(Debug, Clone, Copy)]
struct Ix {
    nx: usize,
    nu: usize,
    n: usize,
    ns: usize,
    form: QpForm,
}

impl Ix {
    /// Sparse form, stage-wise order `[u_0, x_1, s_1, u_1, x_2, s_2, ...]`: the KKT
    /// matrix is then banded by stage before any reordering.
    fn stage(&self) -> usize {
        self.nu + self.nx + self.ns
    }
    /// Input u_k, k = 0..n-1. Condensed form: `[u_0, .., u_{n-1}, s_1, .., s_n]`.
    fn u(&self, k: usize, i: usize) -> usize {
        match self.form {
            QpForm::Sparse => k * self.stage() + i,
            QpForm::Condensed => k * self.nu + i,
        }
    }
    /// State x_{k} for k = 1..=n (sparse form only).
    fn x(&self, k: usize, i: usize) -> usize {
        debug_assert_eq!(self.form, QpForm::Sparse);
        (k - 1) * self.stage() + self.nu + i
    }
    /// Slack j of step k = 1..=n.
    fn s(&self, k: usize, j: usize) -> usize {
        match self.form {
            QpForm::Sparse => (k - 1) * self.stage() + self.nu + self.nx + j,
            QpForm::Condensed => self.n * self.nu + (k - 1) * self.ns + j,
        }
    }
    fn len(&self) -> usize {
        match self.form {
            QpForm::Sparse => self.n * self.stage(),
            QpForm::Condensed => self.n * (self.nu + self.ns),
        }
    }
}

/// Work buffers of the condensed form, allocated once. With `G_a = Ad^a Bd Su` (the
/// response of the state `a + 1` steps after a unit scaled input) and the free
/// response `Phi_k` (`x_k` with all inputs zero), `x_k = Phi_k + sum_{l<k} G_{k-1-l} u_l`.
struct Condensing {
    /// `[G_0, G_1, .., G_{n-1}]`: nx x (n nu).
    g: DMatrix<f64>,
    /// `W G`: nx x (n nu), with `W` the state-cost matrix.
    wg: DMatrix<f64>,
    /// `G' W G`: (n nu) x (n nu).
    gwg: DMatrix<f64>,
    /// `[Phi_1, .., Phi_n]`: nx x n.
    phi: DMatrix<f64>,
    /// `W Phi_k - omega` (columns), with `omega` the cost's linear term in `x`.
    r: DMatrix<f64>,
    /// `G' r`: (n nu) x n.
    gr: DMatrix<f64>,
    /// State-cost matrix `W = diag(q) + sum_o w_o g_o g_o'`.
    w: DMatrix<f64>,
    /// `omega = q x_ref + sum_o w_o t_o g_o`.
    omega: DVector<f64>,
    /// Soft-row gradients through `G`: row j, column block a is `g_j G_a`.
    sg: DMatrix<f64>,
    /// Soft-row values of the free response: `g_j Phi_k`, ns x n.
    sphi: DMatrix<f64>,
}

impl Condensing {
    /// The state cost of the free response, `sum_k Phi_k' W Phi_k - 2 omega' Phi_k`,
    /// as last filled: the constant the condensed objective leaves out and the
    /// sparse one carries.
    fn free_cost(&self) -> f64 {
        (0..self.phi.ncols())
            .map(|k| {
                let (phi, r) = (self.phi.column(k), self.r.column(k));
                // Phi' W Phi - 2 omega' Phi = Phi' (W Phi - omega) - omega' Phi.
                phi.dot(&r) - self.omega.dot(&phi)
            })
            .sum()
    }

    fn new(nx: usize, nu: usize, n: usize, ns: usize) -> Self {
        Self {
            g: DMatrix::zeros(nx, n * nu),
            wg: DMatrix::zeros(nx, n * nu),
            gwg: DMatrix::zeros(n * nu, n * nu),
            phi: DMatrix::zeros(nx, n),
            r: DMatrix::zeros(nx, n),
            gr: DMatrix::zeros(n * nu, n),
            w: DMatrix::zeros(nx, nx),
            omega: DVector::zeros(nx),
            sg: DMatrix::zeros(ns, n * nu),
            sphi: DMatrix::zeros(ns, n),
        }
    }
}

/// The QP with its solver, built once.
pub struct MpcQp {
    shape: QpShape,
    ix: Ix,
    p_pat: Pattern,
    a_pat: Pattern,
    n_eq: usize,
    m: usize,
    solver: Option<DefaultSolver<f64>>,
    // Work buffers, allocated once.
    p_vals: Vec<f64>,
    p_nz: Vec<f64>,
    a_vals: Vec<f64>,
    a_nz: Vec<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    condensing: Option<Condensing>,
    solution: QpSolution,
}

impl std::fmt::Debug for MpcQp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("MpcQp")
            .field("shape", &self.shape)
            .field("variables", &self.ix.len())
            .field("constraints", &self.m)
            .finish()
    }
}

/// Entries of the input-bound rows, the rate rows, the soft rows (their gradient
/// over the decision vector given by `soft_cols(k, j)`) and the slack rows, from
/// `row` on; returns the next row.
fn inequality_entries(
    shape: &QpShape,
    ix: Ix,
    ae: &mut Vec<(usize, usize)>,
    mut row: usize,
    soft_cols: impl Fn(usize, usize) -> Vec<usize>,
) -> usize {
    let (nu, n, ns) = (ix.nu, ix.n, ix.ns);
    for k in 0..n {
        for i in 0..nu {
            ae.push((row, ix.u(k, i)));
            ae.push((row + 1, ix.u(k, i)));
            row += 2;
        }
    }
    for k in 0..n {
        for i in 0..nu {
            if !shape.rate_limited[i] {
                continue;
            }
            for sign_row in 0..2 {
                ae.push((row + sign_row, ix.u(k, i)));
                if k > 0 {
                    ae.push((row + sign_row, ix.u(k - 1, i)));
                }
            }
            row += 2;
        }
    }
    for k in 1..=n {
        for j in 0..ns {
            let (lo, hi) = shape.soft_sides[j];
            let cols = soft_cols(k, j);
            for _side in (0..2).filter(|&side| if side == 0 { hi } else { lo }) {
                for &c in &cols {
                    ae.push((row, c));
                }
                ae.push((row, ix.s(k, j)));
                row += 1;
            }
        }
    }
    for k in 1..=n {
        for j in 0..ns {
            ae.push((row, ix.s(k, j)));
            row += 1;
        }
    }
    row
}

impl MpcQp {
    /// Build the pattern and the solver for `shape`, with `data` as the first values.
    ///
    /// # Errors
    /// Dimension mismatches ([`ControlError::Dimension`]); Clarabel refusing the problem.
    pub fn new(shape: QpShape, data: &QpData) -> Result<Self> {
        check(&shape, data)?;
        let ix = Ix {
            nx: shape.nx,
            nu: shape.nu,
            n: shape.n,
            ns: shape.n_soft,
            form: shape.form,
        };
        let (nx, nu, n, ns) = (ix.nx, ix.nu, ix.n, ix.ns);
        let nvar = ix.len();
        let mut pe = Vec::new();
        let mut ae = Vec::new();
        let (n_eq, m) = match shape.form {
            QpForm::Sparse => {
                // P (upper triangle): inputs and their rate terms, cost states, slacks.
                for k in 0..n {
                    for i in 0..nu {
                        pe.push((ix.u(k, i), ix.u(k, i)));
                        if k + 1 < n {
                            pe.push((ix.u(k, i), ix.u(k + 1, i)));
                        }
                    }
                }
                let xcost = cost_states(&shape);
                for k in 1..=n {
                    for &j in &xcost {
                        for &i in xcost.iter().filter(|&&i| i <= j) {
                            pe.push((ix.x(k, i), ix.x(k, j)));
                        }
                    }
                    for j in 0..ns {
                        pe.push((ix.s(k, j), ix.s(k, j)));
                    }
                }
                // A: dynamics, then the inequalities.
                let mut row = 0;
                for k in 1..=n {
                    for i in 0..nx {
                        ae.push((row, ix.x(k, i)));
                        if k > 1 {
                            for j in 0..nx {
                                ae.push((row, ix.x(k - 1, j)));
                            }
                        }
                        for j in 0..nu {
                            ae.push((row, ix.u(k - 1, j)));
                        }
                        row += 1;
                    }
                }
                let n_eq = row;
                let masks = &shape.soft_masks;
                let m = inequality_entries(&shape, ix, &mut ae, row, |k, j| {
                    (0..nx)
                        .filter(|&i| masks[j][i])
                        .map(|i| ix.x(k, i))
                        .collect()
                });
                (n_eq, m)
            }
            QpForm::Condensed => {
                // P: the whole input block (upper triangle, by columns), slacks.
                for c in 0..n * nu {
                    for r in 0..=c {
                        pe.push((r, c));
                    }
                }
                for k in 1..=n {
                    for j in 0..ns {
                        pe.push((ix.s(k, j), ix.s(k, j)));
                    }
                }
                // A: inequalities only; a soft row of step k depends on u_0..u_{k-1}.
                let m = inequality_entries(&shape, ix, &mut ae, 0, |k, _| {
                    (0..k)
                        .flat_map(|l| (0..nu).map(move |i| ix.u(l, i)))
                        .collect()
                });
                (0, m)
            }
        };
        let p_pat = Pattern::new(nvar, nvar, pe);
        let a_pat = Pattern::new(m, nvar, ae);
        let condensing = (shape.form == QpForm::Condensed).then(|| Condensing::new(nx, nu, n, ns));
        let mut me = Self {
            p_vals: vec![0.0; p_pat.entries.len()],
            p_nz: vec![0.0; p_pat.entries.len()],
            a_vals: vec![0.0; a_pat.entries.len()],
            a_nz: vec![0.0; a_pat.entries.len()],
            q: vec![0.0; nvar],
            b: vec![0.0; m],
            condensing,
            solution: QpSolution {
                status: SolverStatus::Unsolved,
                iterations: 0,
                u: vec![vec![0.0; nu]; n],
                x: vec![vec![0.0; nx]; n],
                slack: vec![vec![0.0; ns]; n],
            },
            shape,
            ix,
            p_pat,
            a_pat,
            n_eq,
            m,
            solver: None,
        };
        me.fill(data);
        // Clarabel's relative gap is relative to the objective, and the forms carry
        // different constants: the sparse objective holds the states' cost (in the
        // reference about -1.6e4, mostly -sum_k q_phi phi_t^2), the condensed one only
        // what the inputs change (about -170). At the same relative tolerance the
        // condensed form would stop ~100 times closer to the optimum in absolute
        // terms, in 8-10 interior-point iterations where the sparse form takes 6.
        // Its absolute gap tolerance is the tolerance times the constant it leaves
        // out, taken at the first QP: the sparse form's stopping rule.
        let tol_gap_abs = match &me.condensing {
            Some(c) => me.shape.tol * c.free_cost().abs().max(1.0),
            None => me.shape.tol,
        };
        let p = me.p_pat.csc(&me.p_vals);
        let a = me.a_pat.csc(&me.a_vals);
        let mut cones = Vec::with_capacity(2);
        if n_eq > 0 {
            cones.push(SupportedConeT::ZeroConeT(n_eq));
        }
        cones.push(SupportedConeT::NonnegativeConeT(m - n_eq));
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(50)
            .tol_gap_abs(tol_gap_abs)
            .tol_gap_rel(me.shape.tol)
            .tol_feas(me.shape.tol)
            .tol_ktratio(me.shape.tol.max(1e-6))
            .iterative_refinement_enable(me.shape.refine)
            .iterative_refinement_max_iter(2)
            .build()
            .map_err(|e| ControlError::Solver(format!("settings: {e}")))?;
        me.solver = Some(
            DefaultSolver::new(&p, &me.q, &a, &me.b, &cones, settings)
                .map_err(|e| ControlError::Solver(format!("setup: {e}")))?,
        );
        Ok(me)
    }

    /// KKT residuals of the last solution, in the scaled variables:
    /// `(|P x + q + A' y|_inf, |A x + s - b|_inf, s'y)` with the dual `y` and the
    /// cone slack `s` of Clarabel's form `min 1/2 x'Px + q'x, A x + s = b, s in K`.
    pub fn kkt_residuals(&self) -> Option<(f64, f64, f64)> {
        let sol = &self.solver.as_ref()?.solution;
        let p = self.p_pat.csc(&self.p_vals);
        let a = self.a_pat.csc(&self.a_vals);
        let n = self.ix.len();
        let mut stat = self.q.clone();
        // P is stored upper triangular: apply it symmetrically.
        for c in 0..n {
            for k in p.colptr[c]..p.colptr[c + 1] {
                let r = p.rowval[k];
                let v = p.nzval[k];
                stat[r] += v * sol.x[c];
                if r != c {
                    stat[c] += v * sol.x[r];
                }
            }
        }
        let mut prim: Vec<f64> = sol.s.iter().zip(&self.b).map(|(s, b)| s - b).collect();
        for c in 0..n {
            for k in a.colptr[c]..a.colptr[c + 1] {
                let r = a.rowval[k];
                stat[c] += a.nzval[k] * sol.z[r];
                prim[r] += a.nzval[k] * sol.x[c];
            }
        }
        let inf = |v: &[f64]| v.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        let comp: f64 = sol.s.iter().zip(&sol.z).map(|(s, z)| s * z).sum();
        Some((inf(&stat), inf(&prim), comp))
    }

    /// The problem as last filled, in Clarabel's form (for a second solver on the
    /// same QP): `P` (upper triangle), `q`, `A`, `b`, and the number of leading
    /// equality rows (the rest are `A z <= b`). Allocates; not for the control loop.
    pub fn matrices(&self) -> QpMatrices {
        QpMatrices {
            p: self.p_pat.csc(&self.p_vals),
            q: self.q.clone(),
            a: self.a_pat.csc(&self.a_vals),
            b: self.b.clone(),
            n_eq: self.n_eq,
        }
    }

    /// The last solution.
    pub fn solution(&self) -> &QpSolution {
        &self.solution
    }

    /// Unscale a solution vector of the decision variables into the first input.
    pub fn first_input(&self, z: &[f64]) -> Vec<f64> {
        (0..self.ix.nu)
            .map(|i| z[self.ix.u(0, i)] * self.shape.u_scale[i])
            .collect()
    }

    /// The dual of the last solution (one per constraint row, in build order).
    pub fn duals(&self) -> Option<&[f64]> {
        self.solver.as_ref().map(|s| s.solution.z.as_slice())
    }

    /// The number of leading equality rows (the dynamics of the sparse form; none in
    /// the condensed form).
    pub fn equality_rows(&self) -> usize {
        self.n_eq
    }

    /// Number of variables and constraints.
    pub fn size(&self) -> (usize, usize) {
        (self.ix.len(), self.m)
    }

    /// The shape.
    pub fn shape(&self) -> &QpShape {
        &self.shape
    }

    /// Overwrite the values and solve. Allocates nothing of its own: the value
    /// arrays, `q`, `b` and the returned solution are buffers kept from setup.
    ///
    /// # Errors
    /// Dimension mismatches; Clarabel refusing the update.
    pub fn solve(&mut self, data: &QpData) -> Result<&QpSolution> {
        check(&self.shape, data)?;
        self.fill(data);
        self.p_pat.scatter(&self.p_vals, &mut self.p_nz);
        self.a_pat.scatter(&self.a_vals, &mut self.a_nz);
        let Some(solver) = self.solver.as_mut() else {
            return Err(ControlError::Solver("the solver was not built".into()));
        };
        let up =
            |e: clarabel::solver::DataUpdateError| ControlError::Solver(format!("update: {e}"));
        solver.update_P(&self.p_nz).map_err(up)?;
        solver.update_A(&self.a_nz).map_err(up)?;
        solver.update_q(&self.q).map_err(up)?;
        solver.update_b(&self.b).map_err(up)?;
        solver.solve();
        let sol = &solver.solution;
        let ix = self.ix;
        let (su, sx) = (&self.shape.u_scale, &self.shape.x_scale);
        let out = &mut self.solution;
        out.status = sol.status;
        out.iterations = sol.iterations;
        for k in 0..ix.n {
            for i in 0..ix.nu {
                out.u[k][i] = sol.x[ix.u(k, i)] * su[i];
            }
            for j in 0..ix.ns {
                out.slack[k][j] = sol.x[ix.s(k + 1, j)];
            }
        }
        match ix.form {
            QpForm::Sparse => {
                for k in 0..ix.n {
                    for i in 0..ix.nx {
                        out.x[k][i] = sol.x[ix.x(k + 1, i)] * sx[i];
                    }
                }
            }
            QpForm::Condensed => {
                // The predicted states from the inputs, step by step.
                for k in 0..ix.n {
                    for i in 0..ix.nx {
                        let mut v = data.cd[i];
                        for j in 0..ix.nx {
                            let prev = if k == 0 { data.x0[j] } else { out.x[k - 1][j] };
                            v += data.ad[(i, j)] * prev;
                        }
                        for j in 0..ix.nu {
                            v += data.bd[(i, j)] * out.u[k][j];
                        }
                        out.x[k][i] = v;
                    }
                }
            }
        }
        Ok(&self.solution)
    }

    /// Fill the value arrays (in pattern order), `q` and `b` from `data`.
    fn fill(&mut self, d: &QpData) {
        self.q.iter_mut().for_each(|v| *v = 0.0);
        let (a, row) = match self.ix.form {
            QpForm::Sparse => self.fill_sparse(d),
            QpForm::Condensed => self.fill_condensed(d),
        };
        self.fill_inequalities(d, a, row);
    }

    /// P, q and the dynamics rows of the sparse form; returns the cursors into
    /// `a_vals` and the rows.
    fn fill_sparse(&mut self, d: &QpData) -> (usize, usize) {
        let ix = self.ix;
        let (nx, nu, n, ns) = (ix.nx, ix.nu, ix.n, ix.ns);
        // --- P (upper triangle, pattern order) and q. The cost is 1/2 z'Pz + q'z,
        // so P carries twice the weights.
        let mut p = 0;
        for k in 0..n {
            for i in 0..nu {
                let (diag, off, lin) = input_cost(d, self.shape.u_scale[i], n, k, i);
                self.p_vals[p] = diag;
                p += 1;
                if k + 1 < n {
                    self.p_vals[p] = off;
                    p += 1;
                }
                self.q[ix.u(k, i)] = lin;
            }
        }
        let sx = &self.shape.x_scale;
        let xcost = cost_states(&self.shape);
        for k in 1..=n {
            for &j in &xcost {
                for &i in xcost.iter().filter(|&&i| i <= j) {
                    let mut v = if i == j { d.q[i] } else { 0.0 };
                    for (o, mask) in d.outputs.iter().zip(&self.shape.output_masks) {
                        if mask[i] && mask[j] {
                            v += o.weight * o.g[i] * o.g[j];
                        }
                    }
                    self.p_vals[p] = 2.0 * v * sx[i] * sx[j];
                    p += 1;
                }
            }
            for i in 0..nx {
                let mut lin = -2.0 * d.q[i] * d.x_ref[i];
                for (o, mask) in d.outputs.iter().zip(&self.shape.output_masks) {
                    if mask[i] {
                        lin -= 2.0 * o.weight * o.target * o.g[i];
                    }
                }
                self.q[ix.x(k, i)] = lin * sx[i];
            }
            for j in 0..ns {
                self.p_vals[p] = 2.0 * d.rho2;
                p += 1;
                self.q[ix.s(k, j)] = d.rho1;
            }
        }
        debug_assert_eq!(p, self.p_vals.len());
        // --- The dynamics rows, divided by the states' scales.
        let su = &self.shape.u_scale;
        let mut a = 0;
        let mut row = 0;
        for k in 1..=n {
            for i in 0..nx {
                let rs = 1.0 / sx[i];
                self.a_vals[a] = sx[i] * rs;
                a += 1;
                if k > 1 {
                    for j in 0..nx {
                        self.a_vals[a] = -d.ad[(i, j)] * sx[j] * rs;
                        a += 1;
                    }
                }
                for j in 0..nu {
                    self.a_vals[a] = -d.bd[(i, j)] * su[j] * rs;
                    a += 1;
                }
                let mut rhs = d.cd[i];
                if k == 1 {
                    for j in 0..nx {
                        rhs += d.ad[(i, j)] * d.x0[j];
                    }
                }
                self.b[row] = rhs * rs;
                row += 1;
            }
        }
        (a, row)
    }

    /// P and q of the condensed form, and the soft rows' gradients through the
    /// dynamics (kept in the work buffers for `fill_inequalities`).
    fn fill_condensed(&mut self, d: &QpData) -> (usize, usize) {
        let ix = self.ix;
        let (nx, nu, n, ns) = (ix.nx, ix.nu, ix.n, ix.ns);
        let Some(c) = self.condensing.as_mut() else {
            unreachable!("the condensed form has its work buffers from setup");
        };
        // G_0 = Bd Su, G_{a+1} = Ad G_a. (Products by hand: nalgebra hands products
        // of this size to matrixmultiply, which allocates its packing buffers.)
        let ad = d.ad.as_slice();
        let g = c.g.as_mut_slice();
        for j in 0..nu {
            let s = self.shape.u_scale[j];
            for i in 0..nx {
                g[j * nx + i] = d.bd[(i, j)] * s;
            }
        }
        for a in 0..n - 1 {
            let (done, rest) = g.split_at_mut((a + 1) * nu * nx);
            mul_nn(&mut rest[..nu * nx], ad, &done[a * nu * nx..], nx, nx, nu);
        }
        // Phi_1 = Ad x0 + cd, Phi_{k+1} = Ad Phi_k + cd.
        let phi = c.phi.as_mut_slice();
        for k in 0..n {
            let (done, rest) = phi.split_at_mut(k * nx);
            let prev = if k == 0 {
                d.x0.as_slice()
            } else {
                &done[(k - 1) * nx..]
            };
            mul_nn(&mut rest[..nx], ad, prev, nx, nx, 1);
            for i in 0..nx {
                rest[i] += d.cd[i];
            }
        }
        // The state cost x'Wx - 2 omega'x, on the cost states and output masks as
        // the sparse form takes them.
        c.w.fill(0.0);
        for i in 0..nx {
            c.w[(i, i)] = d.q[i];
            c.omega[i] = d.q[i] * d.x_ref[i];
        }
        for (o, mask) in d.outputs.iter().zip(&self.shape.output_masks) {
            for i in (0..nx).filter(|&i| mask[i]) {
                c.omega[i] += o.weight * o.target * o.g[i];
                for j in (0..nx).filter(|&j| mask[j]) {
                    c.w[(i, j)] += o.weight * o.g[i] * o.g[j];
                }
            }
        }
        let n_u = nu * n;
        mul_nn(
            c.wg.as_mut_slice(),
            c.w.as_slice(),
            c.g.as_slice(),
            nx,
            nx,
            n_u,
        );
        mul_tn(
            c.gwg.as_mut_slice(),
            c.g.as_slice(),
            c.wg.as_slice(),
            nx,
            n_u,
            n_u,
        );
        mul_nn(
            c.r.as_mut_slice(),
            c.w.as_slice(),
            c.phi.as_slice(),
            nx,
            nx,
            n,
        );
        for k in 0..n {
            for i in 0..nx {
                c.r[(i, k)] -= c.omega[i];
            }
        }
        mul_tn(
            c.gr.as_mut_slice(),
            c.g.as_slice(),
            c.r.as_slice(),
            nx,
            n_u,
            n,
        );
        // P's input block, upper triangle by columns (the pattern's order):
        // H(l1, l2) = 2 sum_{k > max(l1, l2)} G_{k-1-l1}' W G_{k-1-l2}, plus the
        // input costs on the diagonal and between steps k and k + 1 of one input.
        let mut p = 0;
        for col in 0..n_u {
            let (l2, i2) = (col / nu, col % nu);
            for row in 0..=col {
                let (l1, i1) = (row / nu, row % nu);
                let mut v = 0.0;
                for k in l1.max(l2) + 1..=n {
                    v += c.gwg[((k - 1 - l1) * nu + i1, (k - 1 - l2) * nu + i2)];
                }
                v *= 2.0;
                if i1 == i2 && (l1 == l2 || l1 + 1 == l2) {
                    let (diag, off, _) = input_cost(d, self.shape.u_scale[i1], n, l1, i1);
                    v += if l1 == l2 { diag } else { off };
                }
                self.p_vals[p] = v;
                p += 1;
            }
        }
        // q(l) = 2 sum_{k > l} G_{k-1-l}' (W Phi_k - omega), plus the input costs.
        for l in 0..n {
            for i in 0..nu {
                let mut v = 0.0;
                for k in l + 1..=n {
                    v += c.gr[((k - 1 - l) * nu + i, k - 1)];
                }
                let (_, _, lin) = input_cost(d, self.shape.u_scale[i], n, l, i);
                self.q[ix.u(l, i)] = 2.0 * v + lin;
            }
        }
        for k in 1..=n {
            for j in 0..ns {
                self.p_vals[p] = 2.0 * d.rho2;
                p += 1;
                self.q[ix.s(k, j)] = d.rho1;
            }
        }
        debug_assert_eq!(p, self.p_vals.len());
        // The soft rows' gradients g_j G_a and free values g_j Phi_k (masked).
        for (j, (sr, mask)) in d.soft.iter().zip(&self.shape.soft_masks).enumerate() {
            for col in 0..n_u {
                c.sg[(j, col)] = (0..nx)
                    .filter(|&i| mask[i])
                    .map(|i| sr.g[i] * c.g[(i, col)])
                    .sum();
            }
            for k in 0..n {
                c.sphi[(j, k)] = (0..nx)
                    .filter(|&i| mask[i])
                    .map(|i| sr.g[i] * c.phi[(i, k)])
                    .sum();
            }
        }
        (0, 0)
    }

    /// The inequality rows from `a` (cursor into `a_vals`) and `row` on: input
    /// bounds, rates, soft rows, slacks.
    fn fill_inequalities(&mut self, d: &QpData, mut a: usize, mut row: usize) {
        let ix = self.ix;
        let (nx, nu, n, ns) = (ix.nx, ix.nu, ix.n, ix.ns);
        let (sx, su) = (&self.shape.x_scale, &self.shape.u_scale);
        for _k in 0..n {
            for i in 0..nu {
                // u <= hi, -u <= -lo, in units of the input's scale.
                self.a_vals[a] = 1.0;
                self.a_vals[a + 1] = -1.0;
                a += 2;
                self.b[row] = d.u_hi[i] / su[i];
                self.b[row + 1] = -d.u_lo[i] / su[i];
                row += 2;
            }
        }
        for k in 0..n {
            let mut ri = 0;
            for i in 0..nu {
                if !self.shape.rate_limited[i] {
                    continue;
                }
                let r = d.rate[ri];
                ri += 1;
                // u_k - u_{k-1} <= r, -(u_k - u_{k-1}) <= r.
                self.a_vals[a] = 1.0;
                a += 1;
                if k > 0 {
                    self.a_vals[a] = -1.0;
                    a += 1;
                }
                self.a_vals[a] = -1.0;
                a += 1;
                if k > 0 {
                    self.a_vals[a] = 1.0;
                    a += 1;
                }
                let prev = if k == 0 { d.u_prev[i] / su[i] } else { 0.0 };
                self.b[row] = r / su[i] + prev;
                self.b[row + 1] = r / su[i] - prev;
                row += 2;
            }
        }
        for k in 1..=n {
            for (j, ((sr, mask), &(has_lo, has_hi))) in d
                .soft
                .iter()
                .zip(&self.shape.soft_masks)
                .zip(&self.shape.soft_sides)
                .enumerate()
            {
                let rs = 1.0 / sr.scale;
                // g x - s <= hi;  -g x - s <= -lo.
                for (present, sign, bound) in [(has_hi, 1.0, sr.hi), (has_lo, -1.0, -sr.lo)] {
                    if !present {
                        continue;
                    }
                    match self.condensing.as_ref() {
                        Some(c) => {
                            // x_k = Phi_k + sum_{l<k} G_{k-1-l} u_l.
                            for l in 0..k {
                                for i in 0..nu {
                                    self.a_vals[a] = sign * c.sg[(j, (k - 1 - l) * nu + i)] * rs;
                                    a += 1;
                                }
                            }
                            self.b[row] = (bound - sign * c.sphi[(j, k - 1)]) * rs;
                        }
                        None => {
                            for i in (0..nx).filter(|&i| mask[i]) {
                                self.a_vals[a] = sign * sr.g[i] * sx[i] * rs;
                                a += 1;
                            }
                            self.b[row] = bound * rs;
                        }
                    }
                    self.a_vals[a] = -1.0;
                    a += 1;
                    row += 1;
                }
            }
        }
        for _k in 1..=n {
            for _j in 0..ns {
                self.a_vals[a] = -1.0;
                a += 1;
                self.b[row] = 0.0;
                row += 1;
            }
        }
        debug_assert_eq!(a, self.a_vals.len());
        debug_assert_eq!(row, self.m);
    }
}
/// `out = a b` for column-major `a` (m x k) and `b` (k x n).
fn mul_nn(out: &mut [f64], a: &[f64], b: &[f64], m: usize, k: usize, n: usize) {
    for j in 0..n {
        let o = &mut out[j * m..(j + 1) * m];
        o.fill(0.0);
        for l in 0..k {
            let blj = b[j * k + l];
            for (oi, ai) in o.iter_mut().zip(&a[l * m..(l + 1) * m]) {
                *oi += ai * blj;
            }
        }
    }
}

/// `out = a' b` for column-major `a` (k x m) and `b` (k x n).
fn mul_tn(out: &mut [f64], a: &[f64], b: &[f64], k: usize, m: usize, n: usize) {
    for j in 0..n {
        let bj = &b[j * k..(j + 1) * k];
        for i in 0..m {
            out[j * m + i] = a[i * k..(i + 1) * k]
                .iter()
                .zip(bj)
                .map(|(x, y)| x * y)
                .sum();
        }
    }
}

/// The input costs of input `i` at step `k` (scaled by `su`): P's diagonal entry,
/// its entry with step `k + 1`, and q's entry. The cost is `1/2 z'Pz + q'z`, so P
/// carries twice the weights.
fn input_cost(d: &QpData, su: f64, n: usize, k: usize, i: usize) -> (f64, f64, f64) {
    let rd_next = if k + 1 < n { d.rd[i] } else { 0.0 };
    let diag = 2.0 * (d.r[i] + d.rd[i] + rd_next) * su * su;
    let off = -2.0 * d.rd[i] * su * su;
    let mut lin = -2.0 * d.r[i] * d.u_ref[i];
    if k == 0 {
        lin -= 2.0 * d.rd[i] * d.u_prev[i];
    }
    (diag, off, lin * su)
}

/// States that carry cost (a diagonal weight or an output cost): the P pattern.
fn cost_states(s: &QpShape) -> Vec<usize> {
    (0..s.nx)
        .filter(|&i| s.weighted[i] || s.output_masks.iter().any(|m| m[i]))
        .collect()
}

fn check(s: &QpShape, d: &QpData) -> Result<()> {
    let dim = |what: &'static str, expected: usize, got: usize| {
        if expected == got {
            Ok(())
        } else {
            Err(ControlError::Dimension {
                what,
                expected,
                got,
            })
        }
    };
    dim("Ad rows", s.nx, d.ad.nrows())?;
    dim("Ad columns", s.nx, d.ad.ncols())?;
    dim("Bd rows", s.nx, d.bd.nrows())?;
    dim("Bd columns", s.nu, d.bd.ncols())?;
    dim("cd", s.nx, d.cd.len())?;
    dim("x0", s.nx, d.x0.len())?;
    dim("state weights q", s.nx, d.q.len())?;
    dim("state reference", s.nx, d.x_ref.len())?;
    dim("input weights r", s.nu, d.r.len())?;
    dim("input reference", s.nu, d.u_ref.len())?;
    dim("input-rate weights", s.nu, d.rd.len())?;
    dim("previous input", s.nu, d.u_prev.len())?;
    dim("input lower bounds", s.nu, d.u_lo.len())?;
    dim("input upper bounds", s.nu, d.u_hi.len())?;
    dim("rate-limit flags", s.nu, s.rate_limited.len())?;
    dim(
        "rate limits",
        s.rate_limited.iter().filter(|r| **r).count(),
        d.rate.len(),
    )?;
    dim("soft rows", s.n_soft, d.soft.len())?;
    dim("soft-row masks", s.n_soft, s.soft_masks.len())?;
    dim("soft-row sides", s.n_soft, s.soft_sides.len())?;
    dim("output-cost masks", s.n_out, s.output_masks.len())?;
    dim("weighted-state flags", s.nx, s.weighted.len())?;
    for m in s.soft_masks.iter().chain(&s.output_masks) {
        dim("mask length", s.nx, m.len())?;
    }
    for i in 0..s.nx {
        if !s.weighted[i] && d.q[i] != 0.0 {
            return Err(ControlError::Dimension {
                what: "a state weight outside the weighted states",
                expected: 0,
                got: i,
            });
        }
    }
    dim("output costs", s.n_out, d.outputs.len())?;
    dim("state scales", s.nx, s.x_scale.len())?;
    dim("input scales", s.nu, s.u_scale.len())?;
    for r in &d.soft {
        dim("soft-row gradient", s.nx, r.g.len())?;
    }
    for o in &d.outputs {
        dim("output-cost gradient", s.nx, o.g.len())?;
    }
    if s.n == 0 {
        return Err(ControlError::Dimension {
            what: "horizon",
            expected: 1,
            got: 0,
        });
    }
    Ok(())
}
