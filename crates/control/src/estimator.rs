//! Estimators: what stands between the sensors and a controller.
//!
//! An [`Estimator`] is reset with the loop's context (the controller's nominal
//! parameters and believed turn, never the truth) and updated at every control
//! step with the sensor readings that have arrived since the last
//! ([`crate::sensing::Reading`], each with the inputs applied at its sample
//! time); it returns an [`Estimate`]: the 13 states, the rider's integrator,
//! their standard deviations, and the road's friction scale if it estimates one.
//!
//! [`Knowledge`] says what the controller knows in a run: the plant's true state
//! (`FullState`, the estimator named `truth` in summaries; today's behaviour) or
//! what an estimator makes of the readings. A user's estimator is written as a
//! user's controller is, outside this crate:
//!
//! ```
//! use motodyn_control::controller::{ControllerError, LoopContext};
//! use motodyn_control::estimator::{Estimate, Estimator};
//! use motodyn_control::sensing::{Reading, Value};
//!
//! /// The believed turn, with roll rate and wheel spins from the sensors.
//! #[derive(Default)]
//! struct Naive(Option<Estimate>);
//!
//! impl Estimator for Naive {
//!     fn name(&self) -> &str {
//!         "naive"
//!     }
//!     fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
//!         self.0 = Some(Estimate::exact(ctx.trim.x, 0.0));
//!         Ok(())
//!     }
//!     fn update(&mut self, _t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError> {
//!         let e = self.0.as_mut().ok_or("not reset")?;
//!         for r in readings {
//!             match r.value {
//!                 Value::Imu { gyro, .. } => e.x[5] = gyro[0],
//!                 Value::Wheels { rear, front } => (e.x[7], e.x[8]) = (rear, front),
//!                 Value::Steer { delta } => e.x[1] = delta,
//!             }
//!         }
//!         Ok(*e)
//!     }
//! }
//! ```

use crate::controller::{ControllerError, LoopContext};
use crate::sensing::Reading;
use motodyn_model::state::NX;
use nalgebra::SVector;

/// The road's friction scale as estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Friction {
    /// The scale on the nominal magic-formula peaks.
    pub scale: f64,
    /// Its standard deviation.
    pub sd: f64,
}

/// What the controller knows of the plant at a control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    /// The 13 states (`motodyn_model::state`).
    pub x: SVector<f64, NX>,
    /// The rider's integral of `phi - phi_t` (rad s).
    pub rider_integrator: f64,
    /// Standard deviations of `x` (zero when exact).
    pub sd: SVector<f64, NX>,
    /// The friction scale, if the estimator estimates it.
    pub friction: Option<Friction>,
}

impl Estimate {
    /// An exact estimate: these states and rider integrator, no uncertainty, no
    /// friction estimate.
    pub fn exact(x: SVector<f64, NX>, rider_integrator: f64) -> Self {
        Self {
            x,
            rider_integrator,
            sd: SVector::zeros(),
            friction: None,
        }
    }
}

/// A state estimator in the closed loop.
pub trait Estimator {
    /// Short name for summaries ("ekf", a user's).
    fn name(&self) -> &str;

    /// Prepare for a run (the controller's nominal model and believed turn).
    ///
    /// # Errors
    /// The estimator cannot work with this plant or scenario.
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError>;

    /// The estimate at control step time `t`, given the readings that arrived
    /// since the last call (in sample-time order, none before `t`).
    ///
    /// # Errors
    /// The estimator failed (the run stops with the error, its name and the time).
    fn update(&mut self, t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError>;
}

impl<E: Estimator + ?Sized> Estimator for Box<E> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        (**self).reset(ctx)
    }
    fn update(&mut self, t: f64, readings: &[Reading]) -> Result<Estimate, ControllerError> {
        (**self).update(t, readings)
    }
}

/// What a controller knows in a run.
pub enum Knowledge<'a> {
    /// The plant's true states and the rider's integrator, exactly (the
    /// estimator `truth`).
    FullState,
    /// What this estimator makes of the sensor readings.
    Estimated(&'a mut dyn Estimator),
}

impl Knowledge<'_> {
    /// `"full_state"` or `"sensors"`.
    pub fn information(&self) -> &'static str {
        match self {
            Self::FullState => "full_state",
            Self::Estimated(_) => "sensors",
        }
    }

    /// The estimator's name: `"truth"` for the full state.
    pub fn estimator(&self) -> String {
        match self {
            Self::FullState => "truth".into(),
            Self::Estimated(e) => e.name().to_string(),
        }
    }
}
