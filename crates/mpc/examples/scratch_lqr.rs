use motodyn_model::ModelKind;
use motodyn_model::scenario::Scenario;
use motodyn_mpc::closed_loop::run;
use motodyn_mpc::controller::*;
use motodyn_mpc::lqr::{LqrController, Schedule};
use motodyn_mpc::settings::MpcSettings;

struct Spy(LqrController);
impl Controller for Spy {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn period(&self) -> Option<f64> {
        self.0.period()
    }
    fn reset(&mut self, c: &LoopContext<'_>) -> Result<(), ControllerError> {
        self.0.reset(c)?;
        let d = self.0.design().unwrap();
        println!(
            "rho {} iters {} resid {:e}",
            d.spectral_radius, d.dare.iterations, d.dare.residual
        );
        println!("K {:.4}", d.k);

        Ok(())
    }
    fn step(&mut self, o: &Observation) -> Result<Command, ControllerError> {
        let c = self.0.step(o)?;
        if (o.t * 100.0).round() as i64 % 10 == 0 || o.t > 1.2 {
            println!(
                "t {:.2} phi {:.4} trw {:?} tau {:.3} dem {}",
                o.t, o.x[0], c.trw, c.tau_add, o.brake_demand
            );
        }
        Ok(c)
    }
}

fn main() {
    let s = Scenario::reference();
    let sched = if std::env::args().any(|a| a == "every") {
        Schedule::EveryStep
    } else {
        Schedule::Fixed
    };
    let mut c = Spy(LqrController::new(MpcSettings::default(), sched));
    let r = run(&s, ModelKind::S3, &mut c).unwrap();
    println!(
        "fall {:?} clamps {:?} ratio {:?}",
        r.fall_time,
        r.clamps,
        r.brake_impulse_ratio(5.0, 6.5)
    );
}
