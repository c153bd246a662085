//! Tyres (docs/MODEL.md section 4, the paper's eqs. 22-31).
//!
//! Pure functions from the contact kinematics and the wheel spin to the steady
//! forces X', Y'; the relaxation (eq. 31) lives in the model's state.
//!
//! Low speed: the slips divide by the wheel's forward speed `x_w`. Below
//! `v_min` (a parameter, 1 m/s by default) the denominator `|x_w|` is replaced by
//! `v_min/2 + x_w^2/(2 v_min)` (same value and slope at `v_min`, never below
//! `v_min/2`), so nothing becomes NaN at rest; above `v_min` the slips are exact.
//! The model is not valid below a few m/s (no rolling resistance, no load transfer,
//! tyre relaxation scaled with speed).

use crate::Scalar;
use crate::params::{CombinedSlip, MagicFormula, Params, TyreParams};

/// Coefficients of one tyre, with the vertical load folded in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tyre {
    /// |Z| (N).
    pub z_abs: f64,
    /// Longitudinal magic formula B, C, D, E.
    pub bx: f64,
    /// Cx.
    pub cx: f64,
    /// Dx.
    pub dx: f64,
    /// Ex.
    pub ex: f64,
    /// Lateral B, chosen so that |Z| By Cy Dy = C_alpha.
    pub by: f64,
    /// Cy.
    pub cy: f64,
    /// Dy.
    pub dy: f64,
    /// Ey.
    pub ey: f64,
    /// Camber over cornering stiffness, k_phi / k_alpha (eq. 26).
    pub camber_ratio: f64,
    /// Lateral relaxation length (m).
    pub relax_y: f64,
    /// Longitudinal relaxation length (m).
    pub relax_x: f64,
    /// Combined-slip rule.
    pub combined: CombinedSlip,
    /// Low-speed regularization threshold (m/s).
    pub v_min: f64,
}

impl Tyre {
    /// Build from the linear tyre data, the magic formula and the load `z` (N, negative).
    pub fn new(t: &TyreParams, mf: &MagicFormula, z: f64) -> Self {
        let z_abs = z.abs();
        Self {
            z_abs,
            bx: mf.bx,
            cx: mf.cx,
            dx: mf.dx,
            ex: mf.ex,
            by: t.c_alpha / (z_abs * mf.cy * mf.dy),
            cy: mf.cy,
            dy: mf.dy,
            ey: mf.ey,
            camber_ratio: t.c_phi / t.c_alpha,
            relax_y: t.relax_y,
            relax_x: t.relax_x,
            combined: mf.combined,
            v_min: mf.v_min,
        }
    }

    /// The rear tyre of a parameter set.
    pub fn rear(p: &Params) -> Self {
        Self::new(&p.rear_tyre, &p.magic_formula, p.loads.zr)
    }

    /// The front tyre of a parameter set.
    pub fn front(p: &Params) -> Self {
        Self::new(&p.front_tyre, &p.magic_formula, p.loads.zf)
    }

    /// Pure longitudinal force X0(lambda), eq. (25).
    pub fn x0<T: Scalar>(&self, lambda: T) -> T {
        magic(lambda, self.bx, self.cx, self.dx, self.ex) * self.z_abs
    }

    /// Pure lateral force Y0(alpha_eq), eq. (27).
    pub fn y0<T: Scalar>(&self, alpha_eq: T) -> T {
        magic(alpha_eq, self.by, self.cy, self.dy, self.ey) * self.z_abs
    }

    /// The longitudinal slip at which the pure longitudinal force peaks: where
    /// `C atan(B l - E (B l - atan(B l))) = pi/2`, found by bisection (the
    /// argument grows with `l` for `E < 1`); `None` when the formula has no
    /// interior peak (`C <= 1`, `E >= 1`, `B <= 0`).
    pub fn peak_slip_x(&self) -> Option<f64> {
        magic_peak(self.bx, self.cx, self.ex)
    }

    /// The equivalent slip angle (rad) at which the pure lateral force peaks, as
    /// [`Tyre::peak_slip_x`] with the lateral coefficients.
    pub fn peak_slip_y(&self) -> Option<f64> {
        magic_peak(self.by, self.cy, self.ey)
    }

    /// Peak longitudinal force |Z| Dx (N).
    pub fn peak_x(&self) -> f64 {
        self.z_abs * self.dx
    }

    /// Peak lateral force |Z| Dy (N).
    pub fn peak_y(&self) -> f64 {
        self.z_abs * self.dy
    }

    /// Slips of this wheel from its forward speed `x_w`, lateral speed `y_w`, spin
    /// rate `spin` (positive forward), radius and camber.
    pub fn slips<T: Scalar>(&self, x_w: T, y_w: T, spin: T, radius: f64, camber: T) -> Slips<T> {
        let den = if x_w.re().abs() >= self.v_min {
            x_w.abs()
        } else {
            x_w * x_w * (0.5 / self.v_min) + self.v_min * 0.5
        };
        // eq. (23) written as (R thd - x_w)/|x_w|: the same for x_w > 0.
        let lambda = (spin * radius - x_w) / den;
        let alpha = -(y_w / den).atan(); // eq. (24)
        let alpha_eq = alpha + camber * self.camber_ratio; // eq. (26)
        Slips {
            lambda,
            alpha,
            alpha_eq,
        }
    }

    /// Steady forces (X', Y') for the given slips, eqs. (28)-(30).
    pub fn forces<T: Scalar>(&self, s: &Slips<T>) -> (T, T) {
        match self.combined {
            CombinedSlip::Paper => {
                // eq. (30) with the sign of the pure-slip force kept:
                // X' = |sigma_x|/sigma X0(lambda). The 1/(1+lambda) of eq. (28) cancels in
                // the ratios, so they are taken from (lambda, tan alpha_eq) directly and
                // stay defined at wheel lock. See [`SLIP_EPS`] for the regularization
                // that makes them smooth at zero combined slip.
                let tx = s.lambda;
                let ty = s.alpha_eq.tan();
                let e2 = SLIP_EPS * SLIP_EPS;
                let sigma = (tx * tx + ty * ty + e2).sqrt();
                let wx = (tx * tx + e2).sqrt() / sigma;
                let wy = (ty * ty + e2).sqrt() / sigma;
                (self.x0(s.lambda) * wx, self.y0(s.alpha_eq) * wy)
            }
            CombinedSlip::Pacejka => {
                // X' = sigma_x F0x(sigma)/sigma: F0(sigma)/sigma is smooth, -> B C D |Z| at 0.
                let (sx, sy) = s.theoretical();
                let sigma = (sx * sx + sy * sy + SLIP_EPS * SLIP_EPS).sqrt();
                let fx = magic(sigma, self.bx, self.cx, self.dx, self.ex) * self.z_abs;
                let fy = magic(sigma, self.by, self.cy, self.dy, self.ey) * self.z_abs;
                (sx * fx / sigma, sy * fy / sigma)
            }
        }
    }

    /// Relaxation, eq. (31): (dX/dt, dY/dt) with the vehicle speed x1 as printed.
    pub fn relaxation<T: Scalar>(&self, x1: T, steady: (T, T), state: (T, T)) -> (T, T) {
        (
            x1 * (steady.0 - state.0) / self.relax_x,
            x1 * (steady.1 - state.1) / self.relax_y,
        )
    }
}

/// Regularization of the combined-slip weights (eq. 30) at zero combined slip.
///
/// Read literally, `|sigma_x|/sigma` is 0/0 at zero slip and jumps from 1 to 0 across
/// an arbitrarily thin region around each axis (at lambda = 1e-16 from rounding,
/// alpha = 0, the lateral stiffness would be zero). The weights are taken as
/// `sqrt(t_x^2 + eps^2) / sqrt(t_x^2 + t_y^2 + eps^2)` with `eps = 1e-6`: exactly 1 with
/// zero derivative at zero slip (so the Jacobian at straight running is the pure-slip
/// stiffnesses with no cross terms, docs/MODEL.md section 4), and within 1e-6 relative of
/// eq. (30) once the slips exceed 1e-3.
pub const SLIP_EPS: f64 = 1e-6;

/// The slips of one wheel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Slips<T> {
    /// Longitudinal slip lambda, eq. (23): > 0 in traction.
    pub lambda: T,
    /// Sideslip alpha, eq. (24) (rad).
    pub alpha: T,
    /// Equivalent sideslip with camber, eq. (26) (rad).
    pub alpha_eq: T,
}

/// Floor on 1 + lambda in the theoretical slips (a locked wheel has 1 + lambda = 0).
pub const ONE_PLUS_LAMBDA_MIN: f64 = 1e-3;

impl<T: Scalar> Slips<T> {
    /// Theoretical slips (sigma_x, sigma_y), eq. (28), with 1 + lambda floored at
    /// [`ONE_PLUS_LAMBDA_MIN`] so that a locked wheel gives large finite values.
    pub fn theoretical(&self) -> (T, T) {
        let mut den = self.lambda + 1.0;
        if den.re() < ONE_PLUS_LAMBDA_MIN {
            den = T::from(ONE_PLUS_LAMBDA_MIN);
        }
        (self.lambda / den, self.alpha_eq.tan() / den)
    }
}

/// The magic formula without the load: `D sin(C atan(B s - E (B s - atan(B s))))` (eq. 22).
pub fn magic<T: Scalar>(s: T, b: f64, c: f64, d: f64, e: f64) -> T {
    let bs = s * b;
    ((bs - (bs - bs.atan()) * e).atan() * c).sin() * d
}

/// Where `C atan(B s - E (B s - atan(B s)))` reaches `pi/2`: the slip of the
/// magic formula's peak, by bisection; `None` without an interior peak.
fn magic_peak(b: f64, c: f64, e: f64) -> Option<f64> {
    if !(c > 1.0 && e < 1.0 && b > 0.0) {
        return None;
    }
    let target = (std::f64::consts::FRAC_PI_2 / c).tan();
    let g = |l: f64| b * l - e * (b * l - (b * l).atan()) - target;
    let (mut lo, mut hi) = (0.0, 1.0);
    while g(hi) < 0.0 {
        hi *= 2.0;
        if hi > 1e6 {
            return None;
        }
    }
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if g(mid) < 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The peaks found by bisection are the magic formula's maxima: the force
    /// there is `D |Z|`, and a little either side it is less.
    #[test]
    fn the_peak_slips_are_where_the_forces_peak() {
        let p = Params::default();
        for t in [Tyre::rear(&p), Tyre::front(&p)] {
            let (sx, sy) = (t.peak_slip_x().unwrap(), t.peak_slip_y().unwrap());
            assert!(sx > 0.01 && sx < 0.5 && sy > 0.05 && sy < 0.5, "{sx} {sy}");
            let (fx, fy) = (t.x0(sx), t.y0(sy));
            assert!((fx - t.peak_x()).abs() < 1e-9 * t.peak_x(), "{fx}");
            assert!((fy - t.peak_y()).abs() < 1e-9 * t.peak_y(), "{fy}");
            for d in [-1e-2, 1e-2] {
                assert!(t.x0(sx + d) < fx && t.y0(sy + d) < fy);
            }
        }
    }
}
