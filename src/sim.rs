//! Settings of a constant-input simulation, as `motodyn simulate` and the Python
//! package's `simulate` make them, with the same refusals.

use motodyn_model::simulate::{Integrator, Settings};

/// The most samples a simulation writes: 1e6 (2000 s at the 2 ms of the
/// shipped scenarios). The trajectory, its table of 37 columns and, from Python,
/// the arrays hold about 600 bytes a sample (0.28 GB of peak memory measured for
/// 456 504 samples of S from Python), so 1e6 samples are about 0.6 GB; the
/// former 1e7 let one call take 6 GB.
pub const MAX_SAMPLES: f64 = 1e6;

/// Adaptive Dormand-Prince with `rtol = atol = tol` and steps of at most 0.02 s.
pub fn dopri5(tol: f64) -> Integrator {
    Integrator::Dopri5 {
        rtol: tol,
        atol: tol,
        h_max: 0.02,
    }
}

/// The settings of a run to `t_end` sampled every `dt` (s), ending at a fall of
/// `fall_deg`.
///
/// # Errors
/// `t_end` or `dt` not finite and positive, or more than [`MAX_SAMPLES`] samples
/// (the message says how many, before any computation).
pub fn settings(
    integrator: Integrator,
    t_end: f64,
    dt: f64,
    fall_deg: f64,
) -> Result<Settings, String> {
    if !(t_end.is_finite() && t_end > 0.0 && dt.is_finite() && dt > 0.0) {
        return Err(format!(
            "t_end ({t_end}) and dt ({dt}) must be finite and positive (s)"
        ));
    }
    let samples = (t_end / dt).floor() + 1.0;
    if samples > MAX_SAMPLES {
        return Err(format!(
            "t_end {t_end} s at dt {dt} s would write {samples:.0} samples, more than \
             {MAX_SAMPLES:.0}: raise dt or shorten t_end"
        ));
    }
    Ok(Settings {
        integrator,
        t_end,
        output_dt: dt,
        fall_angle: Some(fall_deg.to_radians()),
        ..Settings::default()
    })
}
