//! The quasi-steady turn (docs/SCENARIOS.md, "Reference lowside").
//!
//! At a fixed forward speed `x1` and roll `phi`, find the six unknowns
//! `z = [delta, y1, psid, tau, Yr, Yf]` such that
//!
//! - `d(y1)/dt = d(psid)/dt = d(phid)/dt = d(deltad)/dt = 0`,
//! - the tyre forces are relaxed: `Yr = Y'r`, `Yf = Y'f` (`d(Yr)/dt = d(Yf)/dt = 0`),
//!
//! with `phid = deltad = 0`, both wheels rolling without slip (`thd = x_w / R`,
//! so `lambda = 0`), `Xr = Xf = 0` and `Trw = 0`. `x1` is not held: in the turn
//! `Yf sin(gamma)` acts along x1 and the speed decays slowly, which is why this is a
//! quasi-steady state rather than an equilibrium.
//!
//! The residual is `[d(y1)/dt, d(psid)/dt, d(phid)/dt, d(deltad)/dt, Y'r - Yr,
//! Y'f - Yf]` in SI units (m/s^2, rad/s^2, rad/s^2, rad/s^2, N, N); the tyre rows are
//! the model's own `d(Y)/dt` times `relax_y / x1`, so every row sits at its rounding
//! floor (about 1e-12) at the solution and a tolerance of 1e-9 is meaningful for all.
//!
//! Newton's method with the exact 6x6 Jacobian (forward-mode AD through the model's
//! generic right-hand side, `DualSVec64<6>`) and a backtracking line search on a
//! scaled residual norm, inside a continuation in roll from straight running (where
//! `z = 0` is exact): the first step is predicted by the kinematic turn (`psid = g
//! tan(phi) / x1`, `delta` from the wheelbase, the lateral force split by the static
//! loads), later ones by a secant. A step is accepted only if Newton converges near
//! its prediction, so the trim stays on the branch connected to straight running
//! (the equations have other solutions: at 5 m/s and 30 deg Newton from the
//! kinematic guess alone found one with 44 deg of steer). Failed steps are halved;
//! when the step falls below [`TrimOptions::min_roll_step`] the turn is reported as
//! not existing, with the largest roll reached ([`LinearizeError::NoSuchTurn`]).

use crate::error::{LinearizeError, Result};
use motodyn_model::Bike;
use motodyn_model::Scalar;
use motodyn_model::state::*;
use nalgebra::{Const, SMatrix, SVector, U1};
use num_dual::DualSVec64;

/// Names of the trim unknowns, in order.
pub const UNKNOWNS: [&str; 6] = ["delta", "y1", "psid", "tau", "Yr", "Yf"];
/// Names of the trim residuals, in order.
pub const RESIDUALS: [&str; 6] = [
    "d(y1)/dt",
    "d(psid)/dt",
    "d(phid)/dt",
    "d(deltad)/dt",
    "Y'r - Yr",
    "Y'f - Yf",
];

/// Options of the trim solver.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimOptions {
    /// Convergence: largest |residual| (SI units, see the module docs).
    pub tol: f64,
    /// Newton iterations per solve.
    pub max_iter: usize,
    /// First roll step of the continuation (rad).
    pub roll_step: f64,
    /// Smallest roll step before the turn is declared not to exist (rad).
    pub min_roll_step: f64,
}

impl Default for TrimOptions {
    fn default() -> Self {
        Self {
            tol: 1e-9,
            max_iter: 40,
            roll_step: 5f64.to_radians(),
            min_roll_step: 1e-4,
        }
    }
}

/// A steady turn of one model.
#[derive(Debug, Clone, PartialEq)]
pub struct TurnTrim {
    /// Model name.
    pub model: &'static str,
    /// Forward speed x1 (m/s).
    pub speed: f64,
    /// Roll phi (rad).
    pub roll: f64,
    /// Steering angle (rad).
    pub delta: f64,
    /// Lateral speed of A (m/s).
    pub y1: f64,
    /// Yaw rate (rad/s).
    pub psid: f64,
    /// Steering torque (N m).
    pub tau: f64,
    /// Rear lateral force (N).
    pub yr: f64,
    /// Front lateral force (N).
    pub yf: f64,
    /// The full state.
    pub x: SVector<f64, NX>,
    /// The inputs `[tau, 0]`.
    pub u: SVector<f64, NU>,
    /// Largest |residual| at the solution.
    pub residual: f64,
    /// Newton iterations of the last solve.
    pub iterations: usize,
}

impl TurnTrim {
    /// The turn as a rider's reference (roll, steer, yaw rate, torque).
    pub fn reference(&self) -> motodyn_model::laws::TurnReference {
        motodyn_model::laws::TurnReference {
            phi: self.roll,
            delta: self.delta,
            psid: self.psid,
            tau: self.tau,
        }
    }

    /// Turn radius of A's path, `x1 / psid` (m, signed: < 0 for a left turn).
    pub fn radius(&self) -> f64 {
        self.speed / self.psid
    }
}

/// The state and input of a turn at `(speed, roll)` with unknowns `z`, on any scalar.
pub fn turn_state<T: Scalar, B: Bike>(
    bike: &B,
    speed: f64,
    roll: T,
    z: &[T; 6],
) -> (SVector<T, NX>, SVector<T, NU>) {
    let mut x = SVector::<T, NX>::zeros();
    x[PHI] = roll;
    x[DELTA] = z[0];
    x[X1] = T::from(speed);
    x[Y1] = z[1];
    x[PSID] = z[2];
    x[YR] = z[4];
    x[YF] = z[5];
    let [thr, thf] = bike.bike().rolling_spins(&x);
    x[THRD] = thr;
    x[THFD] = thf;
    let mut u = SVector::<T, NU>::zeros();
    u[TAU] = z[3];
    (x, u)
}

/// The residual of the turn conditions (module docs) at unknowns `z`.
pub fn residual<T: Scalar, B: Bike>(bike: &B, speed: f64, roll: T, z: &[T; 6]) -> [T; 6] {
    let (x, u) = turn_state(bike, speed, roll, z);
    let dx = bike.rhs(&x, &u);
    let p = bike.bike().params();
    [
        dx[Y1],
        dx[PSID],
        dx[PHID],
        dx[DELTAD],
        dx[YR] * (p.rear_tyre.relax_y / speed),
        dx[YF] * (p.front_tyre.relax_y / speed),
    ]
}

/// Six equations in six unknowns, on any scalar.
trait Equations {
    fn eval<T: Scalar>(&self, z: &[T; 6]) -> [T; 6];
}

/// The turn at a given roll: unknowns `[delta, y1, psid, tau, Yr, Yf]`.
struct AtRoll<'a, B> {
    bike: &'a B,
    speed: f64,
    roll: f64,
}

impl<B: Bike> Equations for AtRoll<'_, B> {
    fn eval<T: Scalar>(&self, z: &[T; 6]) -> [T; 6] {
        residual(self.bike, self.speed, T::from(self.roll), z)
    }
}

/// The turn at a given yaw rate (radius): unknowns `[delta, y1, phi, tau, Yr, Yf]`.
struct AtYawRate<'a, B> {
    bike: &'a B,
    speed: f64,
    psid: f64,
}

impl<B: Bike> Equations for AtYawRate<'_, B> {
    fn eval<T: Scalar>(&self, w: &[T; 6]) -> [T; 6] {
        let z = [w[0], w[1], T::from(self.psid), w[3], w[4], w[5]];
        residual(self.bike, self.speed, w[2], &z)
    }
}

/// Residual and its exact Jacobian by forward-mode AD.
fn residual_jacobian<E: Equations>(eq: &E, z: &[f64; 6]) -> ([f64; 6], SMatrix<f64, 6, 6>) {
    let zd: [DualSVec64<6>; 6] =
        std::array::from_fn(|i| DualSVec64::<6>::from_re(z[i]).derivative(i));
    let r = eq.eval(&zd);
    let mut jac = SMatrix::<f64, 6, 6>::zeros();
    for (i, ri) in r.iter().enumerate() {
        let e = ri.eps.unwrap_generic(Const::<6>, U1);
        for j in 0..6 {
            jac[(i, j)] = e[j];
        }
    }
    (r.map(|v| v.re), jac)
}

/// Typical sizes of the unknowns and residuals, for the line search and for naming
/// the unknown that moved most.
struct Scales {
    z: [f64; 6],
    r: [f64; 6],
    /// How far a continuation step's solution may be from its prediction.
    trust: [f64; 6],
}

impl Scales {
    fn new<B: Bike>(bike: &B, speed: f64) -> Self {
        let p = bike.bike().params();
        let w = p.loads.zr.abs() + p.loads.zf.abs();
        Self {
            z: [0.01, 0.1, 0.1 * speed.abs().max(1.0).recip(), 10.0, w, w],
            r: [1.0, 1.0, 1.0, 1.0, w, w],
            trust: [0.05, 0.5, 0.05, 5.0, 0.15 * w, 0.15 * w],
        }
    }

    fn merit(&self, r: &[f64; 6]) -> f64 {
        r.iter()
            .zip(self.r.iter())
            .map(|(v, s)| (v / s) * (v / s))
            .sum()
    }
}

fn max_abs(r: &[f64; 6]) -> (f64, usize) {
    let mut worst = (0.0, 0);
    for (i, v) in r.iter().enumerate() {
        let a = if v.is_finite() {
            v.abs()
        } else {
            f64::INFINITY
        };
        if a >= worst.0 {
            worst = (a, i);
        }
    }
    worst
}

/// Result of one Newton solve.
struct Solve {
    z: [f64; 6],
    residual: f64,
    iterations: usize,
}

/// Why one Newton solve stopped.
struct Failure {
    residual: f64,
    residual_index: usize,
    unknown_index: usize,
    iterations: usize,
}

fn newton<B: Bike>(
    bike: &B,
    speed: f64,
    roll: f64,
    z0: [f64; 6],
    opts: &TrimOptions,
) -> std::result::Result<Solve, Failure> {
    let scales = Scales::new(bike, speed);
    solve(&AtRoll { bike, speed, roll }, &scales, z0, opts)
}

fn solve<E: Equations>(
    eq: &E,
    scales: &Scales,
    z0: [f64; 6],
    opts: &TrimOptions,
) -> std::result::Result<Solve, Failure> {
    let mut z = z0;
    let mut last_unknown = 0;
    for it in 0..=opts.max_iter {
        let (r, jac) = residual_jacobian(eq, &z);
        let (res, worst) = max_abs(&r);
        if res < opts.tol {
            // One more full Newton step takes a converged trim to its rounding floor
            // (about 1e-13 here); kept only if it does reduce the residual.
            let mut best = (z, res);
            let rhs = SVector::<f64, 6>::from(r.map(|v| -v));
            if let Some(step) = jac.lu().solve(&rhs) {
                let trial: [f64; 6] = std::array::from_fn(|i| z[i] + step[i]);
                let (rt, _) = max_abs(&eq.eval(&trial));
                if rt < res {
                    best = (trial, rt);
                }
            }
            return Ok(Solve {
                z: best.0,
                residual: best.1,
                iterations: it + 1,
            });
        }
        let fail = Failure {
            residual: res,
            residual_index: worst,
            unknown_index: last_unknown,
            iterations: it,
        };
        if it == opts.max_iter || !res.is_finite() {
            return Err(fail);
        }
        let rhs = SVector::<f64, 6>::from(r.map(|v| -v));
        let Some(step) = jac.lu().solve(&rhs) else {
            return Err(fail);
        };
        if step.iter().any(|v| !v.is_finite()) {
            return Err(fail);
        }
        last_unknown = (0..6)
            .max_by(|&a, &b| {
                (step[a] / scales.z[a])
                    .abs()
                    .total_cmp(&(step[b] / scales.z[b]).abs())
            })
            .unwrap_or(0);
        // Backtracking on the scaled residual norm.
        let m0 = scales.merit(&r);
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let trial: [f64; 6] = std::array::from_fn(|i| z[i] + t * step[i]);
            let rt = eq.eval(&trial);
            let mt = scales.merit(&rt);
            if mt.is_finite() && mt <= (1.0 - 1e-4 * t) * m0 {
                z = trial;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            // At the rounding floor no step reduces the merit: accept if already tiny.
            return Err(fail);
        }
    }
    unreachable!("the loop returns at it == max_iter")
}

/// The kinematic first guess at `(speed, roll)`.
fn first_guess<B: Bike>(bike: &B, speed: f64, roll: f64) -> [f64; 6] {
    let p = bike.bike().params();
    let psid = p.loads.g * roll.tan() / speed;
    let geo = motodyn_model::kinematics::Geometry::new(p, 0.0, 0.0);
    let wheelbase = geo.s.x + p.geometry.b;
    let delta = wheelbase * psid / speed / p.geometry.eps.cos();
    let m = p.mass.mr + p.mass.mf;
    let ysum = m * speed * psid;
    let (zr, zf) = (p.loads.zr.abs(), p.loads.zf.abs());
    [
        delta,
        0.0,
        psid,
        0.0,
        ysum * zr / (zr + zf),
        ysum * zf / (zr + zf),
    ]
}

fn build<B: Bike>(bike: &B, speed: f64, roll: f64, s: &Solve) -> TurnTrim {
    let (x, u) = turn_state(bike, speed, roll, &s.z);
    debug_assert!(x[PHI] == roll);
    TurnTrim {
        model: bike.name(),
        speed,
        roll,
        delta: s.z[0],
        y1: s.z[1],
        psid: s.z[2],
        tau: s.z[3],
        yr: s.z[4],
        yf: s.z[5],
        x,
        u,
        residual: s.residual,
        iterations: s.iterations,
    }
}

/// The quasi-steady turn of `bike` at forward speed `speed` (m/s) and roll `roll`
/// (rad). See the module docs.
///
/// # Errors
/// [`LinearizeError::InvalidInput`] for a non-finite or non-positive speed or a roll
/// outside (-85, 85) deg; [`LinearizeError::NoSuchTurn`] when continuation in roll
/// cannot reach `roll` (the turn does not exist at this speed); never a panic.
pub fn steady_turn<B: Bike>(
    bike: &B,
    speed: f64,
    roll: f64,
    opts: &TrimOptions,
) -> Result<TurnTrim> {
    let v_min = bike.bike().params().magic_formula.v_min;
    if !(speed.is_finite() && speed > v_min) {
        return Err(LinearizeError::InvalidInput {
            what: "trim speed x1 (m/s)",
            value: speed,
            rule: "must be finite and above the tyre's low-speed threshold v_min",
        });
    }
    if !(roll.is_finite() && roll.abs() < 85f64.to_radians()) {
        return Err(LinearizeError::InvalidInput {
            what: "trim roll phi (rad)",
            value: roll,
            rule: "must be finite and within (-85, 85) deg",
        });
    }
    if !(opts.tol.is_finite() && opts.tol > 0.0 && opts.min_roll_step > 0.0) {
        return Err(LinearizeError::InvalidInput {
            what: "trim tolerance",
            value: opts.tol,
            rule: "tolerance and smallest roll step must be positive",
        });
    }
    continuation(bike, speed, 0.0, [0.0; 6], roll, opts)
}

/// Straight running at `speed`: the zero turn (roll, steer, lateral states and tyre
/// forces zero, wheels rolling).
///
/// # Errors
/// As [`steady_turn`].
pub fn straight<B: Bike>(bike: &B, speed: f64) -> Result<TurnTrim> {
    steady_turn(bike, speed, 0.0, &TrimOptions::default())
}

/// The turn at `(speed, roll)` starting Newton from a nearby trim `guess` at the same
/// roll (the previous point of a sweep in speed); falls back to [`steady_turn`]
/// (continuation in roll from straight running) if Newton does not converge or lands
/// far from the guess.
///
/// # Errors
/// As [`steady_turn`].
pub fn steady_turn_from<B: Bike>(
    bike: &B,
    speed: f64,
    roll: f64,
    guess: &TurnTrim,
    opts: &TrimOptions,
) -> Result<TurnTrim> {
    let z = [
        guess.delta,
        guess.y1,
        guess.psid * guess.speed / speed,
        guess.tau,
        guess.yr,
        guess.yf,
    ];
    if speed.is_finite() && speed > 0.0 && roll.is_finite() && (roll - guess.roll).abs() < 1e-12 {
        let scales = Scales::new(bike, speed);
        if let Ok(s) = newton(bike, speed, roll, z, opts)
            && near_prediction(&s.z, &z, &scales)
        {
            return Ok(build(bike, speed, roll, &s));
        }
    }
    steady_turn(bike, speed, roll, opts)
}

/// The steady turn of radius `radius` (m, signed: < 0 for a left turn) at `speed`:
/// the yaw rate is `speed / radius` (the radius of A's path when y1 is small) and the
/// roll is an unknown, `[delta, y1, phi, tau, Yr, Yf]`. Started from the turn at the
/// point-mass roll `atan(speed^2 / (g radius))`.
///
/// # Errors
/// [`LinearizeError::InvalidInput`] for a radius that is not finite or smaller than
/// 1 m; the errors of [`steady_turn`] at the starting roll;
/// [`LinearizeError::NotConverged`] naming the residual and the unknown.
pub fn steady_turn_radius<B: Bike>(
    bike: &B,
    speed: f64,
    radius: f64,
    opts: &TrimOptions,
) -> Result<TurnTrim> {
    if !(radius.is_finite() && radius.abs() >= 1.0) {
        return Err(LinearizeError::InvalidInput {
            what: "turn radius (m)",
            value: radius,
            rule: "must be finite with |radius| >= 1 m",
        });
    }
    let psid = speed / radius;
    let g = bike.bike().params().loads.g;
    let roll0 = (speed * psid / g).atan();
    let start = steady_turn(bike, speed, roll0, opts)?;
    let w0 = [
        start.delta,
        start.y1,
        start.roll,
        start.tau,
        start.yr,
        start.yf,
    ];
    let eq = AtYawRate { bike, speed, psid };
    let scales = Scales::new(bike, speed);
    match solve(&eq, &scales, w0, opts) {
        Ok(sol) => {
            let roll = sol.z[2];
            let z = [sol.z[0], sol.z[1], psid, sol.z[3], sol.z[4], sol.z[5]];
            Ok(build(
                bike,
                speed,
                roll,
                &Solve {
                    z,
                    residual: sol.residual,
                    iterations: sol.iterations,
                },
            ))
        }
        Err(f) => {
            let mut e = not_converged(bike, speed, roll0, &f);
            if let LinearizeError::NotConverged { unknown, .. } = &mut e
                && *unknown == "psid"
            {
                *unknown = "phi";
            }
            Err(e)
        }
    }
}

/// Continue a trim from a known solution `z_from` at roll `from` to roll `to`.
///
/// # Errors
/// As [`steady_turn`].
pub fn continuation<B: Bike>(
    bike: &B,
    speed: f64,
    from: f64,
    z_from: [f64; 6],
    to: f64,
    opts: &TrimOptions,
) -> Result<TurnTrim> {
    let dir = (to - from).signum();
    let mut r_ok = from;
    let mut z_ok = z_from;
    // The previous solution, for the secant predictor.
    let mut prev: Option<(f64, [f64; 6])> = None;
    let mut step = opts.roll_step.abs();
    let mut last: Option<Solve> = None;
    loop {
        if (to - r_ok).abs() <= 0.0 {
            let s = match last {
                Some(s) => s,
                None => newton(bike, speed, to, z_ok, opts)
                    .map_err(|f| not_converged(bike, speed, to, &f))?,
            };
            return Ok(build(bike, speed, to, &s));
        }
        let h = step.min((to - r_ok).abs());
        let r_try = if h >= (to - r_ok).abs() {
            to
        } else {
            r_ok + dir * h
        };
        let guess: [f64; 6] = match prev {
            Some((rp, zp)) if (r_ok - rp).abs() > 0.0 => {
                let k = (r_try - r_ok) / (r_ok - rp);
                std::array::from_fn(|i| z_ok[i] + k * (z_ok[i] - zp[i]))
            }
            // First step: the kinematic turn's increment.
            _ => {
                let (g1, g0) = (
                    first_guess(bike, speed, r_try),
                    first_guess(bike, speed, r_ok),
                );
                std::array::from_fn(|i| z_ok[i] + g1[i] - g0[i])
            }
        };
        // Accept a solution only near the predictor: with the step halved the
        // predictor error shrinks, so the branch from straight running is followed
        // and Newton cannot jump to another branch (a front tyre past its peak, a
        // steering angle of 45 deg) that also solves the equations.
        let scales = Scales::new(bike, speed);
        let near = |z: &[f64; 6]| near_prediction(z, &guess, &scales);
        match newton(bike, speed, r_try, guess, opts) {
            Ok(s) if near(&s.z) => {
                prev = Some((r_ok, z_ok));
                r_ok = r_try;
                z_ok = s.z;
                last = Some(s);
                step *= 1.5;
            }
            _ => {
                step *= 0.5;
                if step < opts.min_roll_step {
                    return Err(LinearizeError::NoSuchTurn {
                        model: bike.name(),
                        speed,
                        roll: to,
                        max_roll: r_ok,
                    });
                }
            }
        }
    }
}

/// A trim solution close enough to its prediction (within a quarter of each
/// unknown's trust size, [`Scales::trust`]).
fn near_prediction(z: &[f64; 6], guess: &[f64; 6], scales: &Scales) -> bool {
    (0..6).all(|i| (z[i] - guess[i]).abs() <= scales.trust[i])
}

fn not_converged<B: Bike>(bike: &B, speed: f64, roll: f64, f: &Failure) -> LinearizeError {
    LinearizeError::NotConverged {
        model: bike.name(),
        speed,
        roll,
        iterations: f.iterations,
        residual: f.residual,
        residual_name: RESIDUALS[f.residual_index],
        unknown: UNKNOWNS[f.unknown_index],
    }
}
