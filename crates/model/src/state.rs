//! The one place that defines the state layouts (docs/MODEL.md section 1).
//!
//! Models S, S3, S2 (eq. 36): `[phi, delta, x1, y1, psid, phid, deltad, thrd, thfd,
//! Xr, Xf, Yr, Yf]`, inputs `[tau, Trw]`, pose `[psi, X, Y]` integrated beside it.
//! Model S1 (eq. 35): `[phi, delta, y1, psid, phid, deltad, Yr, Yf]`, input `tau`.

/// Number of states of S, S3, S2.
pub const NX: usize = 13;

/// Straight running at `speed` (m/s) with roll `phi` (rad) and the wheels
/// rolling (`thrd = speed / rr`, `thfd = speed / rf`), everything else zero:
/// `motodyn simulate --state straight:V:PHI`, the plant FMU's initial state.
pub fn straight_running(p: &crate::Params, speed: f64, phi: f64) -> nalgebra::SVector<f64, NX> {
    let mut x = nalgebra::SVector::<f64, NX>::zeros();
    x[PHI] = phi;
    x[X1] = speed;
    x[THRD] = speed / p.geometry.rr;
    x[THFD] = speed / p.geometry.rf;
    x
}
/// Number of inputs of S, S3, S2.
pub const NU: usize = 2;
/// Number of states of S1.
pub const NX1: usize = 8;

/// Roll angle phi (rad), > 0 leaning right.
pub const PHI: usize = 0;
/// Steering angle delta (rad), > 0 steering right.
pub const DELTA: usize = 1;
/// Forward speed of A in the yaw frame, x1 (m/s).
pub const X1: usize = 2;
/// Lateral speed of A in the yaw frame, y1 (m/s).
pub const Y1: usize = 3;
/// Yaw rate psid (rad/s), > 0 turning right.
pub const PSID: usize = 4;
/// Roll rate (rad/s).
pub const PHID: usize = 5;
/// Steering rate (rad/s).
pub const DELTAD: usize = 6;
/// Rear wheel spin rate (rad/s), > 0 rolling forward.
pub const THRD: usize = 7;
/// Front wheel spin rate (rad/s), > 0 rolling forward.
pub const THFD: usize = 8;
/// Rear longitudinal tyre force (N), > 0 forward.
pub const XR: usize = 9;
/// Front longitudinal tyre force (N), along the wheel heading.
pub const XF: usize = 10;
/// Rear lateral tyre force (N), > 0 to the right.
pub const YR: usize = 11;
/// Front lateral tyre force (N), normal to the wheel heading in the ground plane.
pub const YF: usize = 12;

/// Input: rider steering torque tau (N m).
pub const TAU: usize = 0;
/// Input: rear wheel torque Trw (N m), > 0 drives, < 0 brakes.
pub const TRW: usize = 1;

/// State names of S, S3, S2.
pub const STATE_NAMES: [&str; NX] = [
    "phi", "delta", "x1", "y1", "psid", "phid", "deltad", "thrd", "thfd", "Xr", "Xf", "Yr", "Yf",
];
/// State units of S, S3, S2.
pub const STATE_UNITS: [&str; NX] = [
    "rad", "rad", "m/s", "m/s", "rad/s", "rad/s", "rad/s", "rad/s", "rad/s", "N", "N", "N", "N",
];
/// Input names of S, S3, S2.
pub const INPUT_NAMES: [&str; NU] = ["tau", "Trw"];
/// Input units.
pub const INPUT_UNITS: [&str; NU] = ["N m", "N m"];
/// Pose names, integrated beside the 13 states.
pub const POSE_NAMES: [&str; 3] = ["psi", "X", "Y"];
/// Pose units.
pub const POSE_UNITS: [&str; 3] = ["rad", "m", "m"];

/// S1 state names (eq. 35).
pub const S1_STATE_NAMES: [&str; NX1] =
    ["phi", "delta", "y1", "psid", "phid", "deltad", "Yr", "Yf"];
/// S1 state units.
pub const S1_STATE_UNITS: [&str; NX1] = ["rad", "rad", "m/s", "rad/s", "rad/s", "rad/s", "N", "N"];
/// S1 input names.
pub const S1_INPUT_NAMES: [&str; 1] = ["tau"];
/// S1 input units.
pub const S1_INPUT_UNITS: [&str; 1] = ["N m"];
/// Where each S1 state sits in the 13-state layout.
pub const S1_IN_S: [usize; NX1] = [PHI, DELTA, Y1, PSID, PHID, DELTAD, YR, YF];

/// Quasi-velocity order inside the mechanics, `w = [x1, y1, psid, phid, deltad, thrd, thfd]`.
pub mod w {
    /// x1.
    pub const U: usize = 0;
    /// y1.
    pub const V: usize = 1;
    /// psid.
    pub const R: usize = 2;
    /// phid.
    pub const PHID: usize = 3;
    /// deltad.
    pub const DELTAD: usize = 4;
    /// thrd.
    pub const THR: usize = 5;
    /// thfd.
    pub const THF: usize = 6;
}

/// Left/right mirror of a 13-state vector: phi, delta, y1, psid, phid, deltad, Yr, Yf
/// change sign; x1, spins, Xr, Xf do not.
pub fn mirror_state(x: &[f64; NX]) -> [f64; NX] {
    let mut m = *x;
    for i in [PHI, DELTA, Y1, PSID, PHID, DELTAD, YR, YF] {
        m[i] = -m[i];
    }
    m
}

/// Mirror of the inputs: tau changes sign, Trw does not.
pub fn mirror_input(u: &[f64; NU]) -> [f64; NU] {
    [-u[TAU], u[TRW]]
}
