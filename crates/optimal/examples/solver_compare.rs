//! IPOPT against ripopt (pure Rust) on the same problems: the relaxed limit of
//! the reference lowside cut at `t_end` (S3, from the best fixed cap's run),
//! both with a limited-memory BFGS Hessian and the tolerances `motodyn optimal`
//! uses (1e-6 on the KKT error and on the constraints). Each solution's KKT
//! residual and largest violation are measured by the same function
//! ([`motodyn_optimal::optimality`]) on the same scaled problem.
//!
//! cargo run --release -p motodyn-optimal --features ripopt --example solver_compare -- [t_end ...]
//!
//! (docs/OPTIMAL.md, "The solver", has the table this prints.)

use motodyn_control::{FixedCap, run};
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, S3};
use motodyn_optimal::limit::{Limit, LimitSettings};
use motodyn_optimal::{Nlp, Options};
use std::cell::RefCell;
use std::time::Instant;

/// ripopt's problem trait over one of ours (its callbacks take `&self`; ours
/// cache the shooting maps and take `&mut self`).
struct Adapter<'a, P: Nlp> {
    problem: RefCell<&'a mut P>,
    jacobian: (Vec<usize>, Vec<usize>),
}

impl<P: Nlp> ripopt::NlpProblem for Adapter<'_, P> {
    fn num_variables(&self) -> usize {
        self.problem.borrow().num_variables()
    }
    fn num_constraints(&self) -> usize {
        self.problem.borrow().num_constraints()
    }
    fn bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.problem.borrow().bounds(l, u)
    }
    fn constraint_bounds(&self, l: &mut [f64], u: &mut [f64]) {
        self.problem.borrow().constraint_bounds(l, u)
    }
    fn initial_point(&self, x: &mut [f64]) {
        self.problem.borrow().initial_point(x)
    }
    fn objective(&self, x: &[f64], new_x: bool, f: &mut f64) -> bool {
        match self.problem.borrow_mut().objective(x, new_x) {
            Ok(v) => {
                *f = v;
                true
            }
            Err(_) => false,
        }
    }
    fn gradient(&self, x: &[f64], new_x: bool, g: &mut [f64]) -> bool {
        self.problem.borrow_mut().gradient(x, new_x, g).is_ok()
    }
    fn constraints(&self, x: &[f64], new_x: bool, g: &mut [f64]) -> bool {
        self.problem.borrow_mut().constraints(x, new_x, g).is_ok()
    }
    fn jacobian_structure(&self) -> (Vec<usize>, Vec<usize>) {
        self.jacobian.clone()
    }
    fn jacobian_values(&self, x: &[f64], new_x: bool, v: &mut [f64]) -> bool {
        self.problem
            .borrow_mut()
            .jacobian_values(x, new_x, v)
            .is_ok()
    }
    // Never called: the Hessian is ripopt's limited-memory BFGS.
    fn hessian_structure(&self) -> (Vec<usize>, Vec<usize>) {
        (Vec::new(), Vec::new())
    }
    fn hessian_values(&self, _: &[f64], _: bool, _: f64, _: &[f64], _: &mut [f64]) -> bool {
        false
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let ends: Vec<f64> = std::env::args()
        .skip(1)
        .map(|a| a.parse::<f64>())
        .collect::<Result<_, _>>()?;
    let ends = if ends.is_empty() {
        vec![5.4, 7.0]
    } else {
        ends
    };
    println!(
        "| problem | variables, constraints | solver | status | iterations | solve [s] | speed drop [m/s] | KKT | violation |"
    );
    println!("| --- | --- | --- | --- | ---: | ---: | ---: | ---: | ---: |");
    for t_end in ends {
        let mut scenario = Scenario::reference();
        scenario.run.t_end = t_end;
        let params = scenario.load_params()?;
        // The best fixed cap, by a scan (the start of both solves).
        let mut best = None;
        for cap in (10..=500).step_by(10) {
            let r = run(&scenario, ModelKind::S3, &mut FixedCap { cap: cap as f64 })?;
            if r.held() {
                best = Some(r);
            }
        }
        let r = best.ok_or("no cap holds")?;
        let mut limit = Limit::new(&scenario, S3::new(params)?, LimitSettings::default())?;
        let start = limit.point_from_run(&r);
        let name = format!("reference cut at {t_end} s (S3)");
        let size = format!("{}, {}", limit.num_variables(), limit.num_constraints());

        limit.start_from(start.clone());
        let t = Instant::now();
        let s = motodyn_optimal::solve(
            &mut limit,
            &Options {
                tol: 1e-6,
                constr_viol_tol: 1e-6,
                ..Options::default()
            },
        )?;
        let elapsed = t.elapsed().as_secs_f64();
        println!(
            "| {name} | {size} | IPOPT {} | {} | {} | {elapsed:.1} | {:.5} | {:.1e} | {:.1e} |",
            motodyn_optimal::solver_version().unwrap_or("?"),
            s.status.name(),
            s.iterations,
            limit.speed_drop(&s.x),
            s.kkt_residual,
            s.max_violation
        );

        limit.start_from(start);
        let jacobian = limit.jacobian_structure().into_iter().unzip();
        let options = ripopt::SolverOptions {
            hessian_approximation_lbfgs: true,
            tol: 1e-6,
            constr_viol_tol: 1e-6,
            max_iter: 3000,
            max_wall_time: 600.0,
            print_level: 0,
            ..Default::default()
        };
        let t = Instant::now();
        let res = {
            let adapter = Adapter {
                problem: RefCell::new(&mut limit),
                jacobian,
            };
            ripopt::solve(&adapter, &options)
        };
        let elapsed = t.elapsed().as_secs_f64();
        let (kkt, violation, _) = motodyn_optimal::optimality(
            &mut limit,
            &res.x,
            &res.constraint_multipliers,
            &res.bound_multipliers_lower,
            &res.bound_multipliers_upper,
        );
        println!(
            "| {name} | {size} | ripopt 0.8.2 | {:?} | {} | {elapsed:.1} | {:.5} | {kkt:.1e} | {violation:.1e} |",
            res.status,
            res.iterations,
            limit.speed_drop(&res.x),
        );
    }
    Ok(())
}
