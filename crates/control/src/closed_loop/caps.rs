//! Many constant caps on one case, each run resumed where it parts from the
//! others: a best-cap search runs ten to thirty caps on the same plant, turn and
//! brake, and until the rider's demand first exceeds a cap, that cap's commands
//! are the demand itself, the same for every larger cap.
//!
//! So a cap's run is, bit for bit, any larger cap's run up to the first control
//! step at which the demand exceeds it. [`CapRuns`] keeps a copy of the run's
//! state at each control step where the demand reaches a new low (the steps at
//! which some cap first clips, and the first step, which spares the trims), taken
//! from any run that got there on the demand alone, and starts each cap from the
//! latest copy that is still its own. On the lowside (braking from 5 s of a 10 s
//! run) that spares at least half of every run after the first.

use super::outcome::{ClosedLoopRun, Sample};
use super::steps::{Flow, Loop, State};
use crate::baselines::FixedCap;
use crate::error::{ControlError, Result};
use crate::estimator::Knowledge;
use motodyn_model::scenario::Scenario;
use motodyn_model::{Bike, ModelKind, Params, S, S2, S3};

/// The plant of the runs, built once.
enum Plant {
    S3(S3),
    S(S),
    S2(S2),
}

/// A copy of the run on the demand alone before control step `k`; valid for
/// every cap at or above `-min_before` (the least demand of the steps before).
/// Its recorded samples are the first `samples` of [`CapRuns`]'s path (the
/// copy's own `samples` is left empty): every run on the demand alone records
/// the same ones, so they are kept once.
struct Fork {
    k: usize,
    min_before: f64,
    samples: usize,
    state: State,
}

/// Constant-cap runs ([`FixedCap`] with the full state) of one scenario and
/// plant, sharing what they have in common; each [`CapRuns::run`] returns what
/// [`run_with`](super::run_with) with that cap returns.
pub struct CapRuns<'s> {
    scenario: &'s Scenario,
    truth: Params,
    nominal: Params,
    kind: ModelKind,
    plant: Plant,
    forks: Vec<Fork>,
    /// The samples of the run on the demand alone, as far as a copy needs them.
    path: Vec<Sample>,
}

impl<'s> CapRuns<'s> {
    /// The runs of `scenario` on `plant` with these plant parameters (the
    /// controller's nominal ones as [`run_with`](super::run_with) makes them).
    ///
    /// # Errors
    /// Bad parameters; a plant that is not S3, S or S2.
    pub fn new(scenario: &'s Scenario, params: &Params, plant: ModelKind) -> Result<Self> {
        let nominal = scenario.nominal_params(params)?;
        let p = params.clone();
        let model = match plant {
            ModelKind::S3 => Plant::S3(S3::new(p)?),
            ModelKind::S => Plant::S(S::new(p)?),
            ModelKind::S2 => Plant::S2(S2::new(p)?),
            _ => {
                return Err(ControlError::InvalidSetting {
                    field: "plant",
                    value: f64::NAN,
                    rule: "the plant must be s3, s or s2",
                });
            }
        };
        Ok(Self {
            scenario,
            truth: params.clone(),
            nominal,
            kind: plant,
            plant: model,
            forks: Vec::new(),
            path: Vec::new(),
        })
    }

    /// The run with the brake capped at `cap` (N m).
    ///
    /// # Errors
    /// As [`run_with`](super::run_with) with [`FixedCap`]`{ cap }`.
    pub fn run(&mut self, cap: f64) -> Result<ClosedLoopRun> {
        let (scenario, truth, nominal, kind) =
            (self.scenario, &self.truth, &self.nominal, self.kind);
        let kept = (&mut self.forks, &mut self.path);
        match &self.plant {
            Plant::S3(m) => run_cap(scenario, (kind, m), (truth, nominal), kept, cap),
            Plant::S(m) => run_cap(scenario, (kind, m), (truth, nominal), kept, cap),
            Plant::S2(m) => run_cap(scenario, (kind, m), (truth, nominal), kept, cap),
        }
    }

    /// The copies kept (for tests and accounting).
    pub fn forks(&self) -> usize {
        self.forks.len()
    }
}

/// One cap's run: from the latest copy valid for it, or prepared afresh; copies
/// taken on the way while its commands are still the demand's.
fn run_cap<P: Bike>(
    scenario: &Scenario,
    (kind, plant): (ModelKind, &P),
    (truth, nominal): (&Params, &Params),
    (forks, path): (&mut Vec<Fork>, &mut Vec<Sample>),
    cap: f64,
) -> Result<ClosedLoopRun> {
    let mut controller = FixedCap { cap };
    let level = -cap.abs();
    // A cap that is not finite is never resumed: FixedCap's reset refuses it.
    let from = forks
        .iter()
        .rev()
        .find(|f| cap.is_finite() && f.min_before >= level);
    let (mut min_before, mut run) = match from {
        Some(f) => {
            let mut state = f.state.clone();
            state.samples = path[..f.samples].to_vec();
            (
                f.min_before,
                Loop::resume(scenario, plant, truth, &mut controller, state),
            )
        }
        None => {
            let mut run = Loop::prepare(
                scenario,
                (kind, plant),
                (truth, nominal),
                &mut controller,
                Knowledge::FullState,
            )?;
            run.warm_up()?;
            (f64::INFINITY, run)
        }
    };
    while run.s.k < run.s.n_steps {
        let demand = run.s.law.brake.demand(run.s.t);
        // Every command so far was the demand: this state is every cap's down to
        // `-min_before`; a new low is where some of them first clip.
        if min_before >= level && demand < min_before && !forks.iter().any(|f| f.k == run.s.k) {
            let at = forks.partition_point(|f| f.k < run.s.k);
            // The copy without its samples; the path gets those it lacks.
            let samples = std::mem::take(&mut run.s.samples);
            let state = run.s.clone();
            if path.len() < samples.len() {
                path.extend_from_slice(&samples[path.len()..]);
            }
            run.s.samples = samples;
            forks.insert(
                at,
                Fork {
                    k: run.s.k,
                    min_before,
                    samples: run.s.samples.len(),
                    state,
                },
            );
        }
        min_before = min_before.min(demand);
        if run.step()? == Flow::Ended {
            break;
        }
    }
    Ok(run.finish())
}
