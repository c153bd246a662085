//! A controller of your own in the closed loop, on the public API only: a
//! rule-based slip limiter. It lets the rider's brake through up to a level; while
//! the rear slip is below `LAMBDA_MIN` or the front equivalent slip angle is above
//! `ALPHA_MAX`, it halves the level every step; otherwise it raises the level again
//! at `REAPPLY` N m/s. Plant S, reference lowside; writes `summary.json` (the
//! fields of `mpc_lowside`), a CSV and the plots into `--out DIR`.
//!
//! `cargo run --release --example custom_controller [-- --out DIR]`

use motodyn::mpc::{Entry, summarize, table, write_outputs};
use motodyn_control::closed_loop::run;
use motodyn_control::controller::{Command, Controller, ControllerError, LoopContext, Observation};
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, S};
use std::path::PathBuf;

const LAMBDA_MIN: f64 = -0.05; // rear longitudinal slip, braking
const ALPHA_MAX: f64 = 0.14; // rad (8 deg), front equivalent slip angle
const REAPPLY: f64 = 400.0; // N m/s

struct SlipLimiter {
    bike: Option<S>, // the tyre model, to read the slips off the state
    level: f64,      // the most brake let through (N m, >= 0)
    period: f64,
}

impl Controller for SlipLimiter {
    fn name(&self) -> &str {
        "slip_limiter"
    }

    fn reset(&mut self, ctx: &LoopContext<'_>) -> Result<(), ControllerError> {
        self.bike = Some(S::new(ctx.params.clone())?);
        self.level = f64::INFINITY;
        self.period = ctx.period;
        Ok(())
    }

    fn step(&mut self, obs: &Observation) -> Result<Command, ControllerError> {
        let bike = self.bike.as_ref().ok_or("stepped before reset")?;
        let tyres = bike.tyres(&obs.estimate.x);
        let demand = -obs.brake_demand.min(0.0);
        if tyres.rear.lambda < LAMBDA_MIN || tyres.front.alpha_eq.abs() > ALPHA_MAX {
            self.level = 0.5 * self.level.min(demand);
        } else {
            self.level = (self.level + REAPPLY * self.period).min(demand.max(self.level));
        }
        Ok(Command::brake(-demand.min(self.level)))
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = match args.iter().position(|a| a == "--out") {
        Some(i) => PathBuf::from(args.get(i + 1).ok_or("--out needs a directory")?),
        None => PathBuf::from("out/custom_controller"),
    };
    let scenario = Scenario::reference();
    let mut limiter = SlipLimiter {
        bike: None,
        level: 0.0,
        period: 0.0,
    };
    let run = run(&scenario, ModelKind::S, &mut limiter)?;
    let summary = summarize(&run, None, None);
    let entries = [Entry { run, summary }];
    let files = write_outputs(&scenario, None, &entries, &out)?;
    println!("{}", table(&entries));
    println!("wrote {} files into {}", files.len(), out.display());
    Ok(())
}
