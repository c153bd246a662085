//! The `motodyn` command line: parameters, right-hand sides and simulations of the
//! Bonci et al. (2017) motorcycle models.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand, ValueEnum};
use motodyn::{lowside, modes, mpc};
use motodyn_model::models::AnyModel;
use motodyn_model::scenario::Scenario;
use motodyn_model::simulate::{ConstantInput, Integrator, Outcome, Settings, Trajectory, simulate};
use motodyn_model::state::{self, NU, NX, NX1};
use motodyn_model::{Model, ModelKind, Params};
use nalgebra::SVector;
use std::path::{Path, PathBuf};

#[derive(Parser)]
#[command(
    name = "motodyn",
    version,
    about = "Motorcycle dynamics for active-safety controller design (Bonci et al. 2017 models S, S3, S2, S1)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Parameter files: check one, or print the defaults.
    Params {
        #[command(subcommand)]
        action: ParamsAction,
    },
    /// Print one right-hand side dx/dt = f(x, u) as JSON.
    Rhs {
        /// Model: s, s3, s2, s1 or benchmark.
        #[arg(long)]
        model: String,
        /// State as a JSON array (13 entries; 8 for s1), or `straight:V[:PHI]`.
        #[arg(long)]
        state: String,
        /// Inputs as a JSON array: [tau, Trw] (N m); [tau] for s1.
        #[arg(long)]
        input: String,
        /// Parameter file (TOML); the default set if absent.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Speed of S1 (m/s).
        #[arg(long)]
        x1: Option<f64>,
    },
    /// Simulate with constant inputs and write a CSV (states, pose, inputs, slips).
    Simulate {
        /// Model: s, s3, s2, s1 or benchmark.
        #[arg(long)]
        model: String,
        /// Initial state as a JSON array, or `straight:V[:PHI]` (straight running at V m/s,
        /// wheels rolling, roll PHI rad).
        #[arg(long)]
        state: String,
        /// Parameter file (TOML); the default set if absent.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Steering torque tau (N m).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        tau: f64,
        /// Rear wheel torque Trw (N m), < 0 brakes.
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        trw: f64,
        /// Speed of S1 (m/s).
        #[arg(long)]
        x1: Option<f64>,
        /// End time (s).
        #[arg(long)]
        t_end: f64,
        /// Output sample interval (s).
        #[arg(long, default_value_t = 0.01)]
        dt: f64,
        /// Integrator.
        #[arg(long, value_enum, default_value_t = IntegratorArg::Dopri5)]
        integrator: IntegratorArg,
        /// Relative and absolute tolerance of dopri5.
        #[arg(long, default_value_t = 1e-8)]
        tol: f64,
        /// Step of rk4 (s).
        #[arg(long, default_value_t = 1e-3)]
        step: f64,
        /// Fall angle (deg); the run stops there.
        #[arg(long, default_value_t = 89.0)]
        fall_deg: f64,
        /// Output CSV file.
        #[arg(long)]
        out: PathBuf,
    },
    /// Eigen-analysis across speed: modes named (weave, wobble, capsize, ...) and
    /// tracked, critical speeds; modes.json, modes.csv, report.txt and plots into DIR
    /// (several models: each in DIR/<model>/, compared on shared axes), then
    /// summary.json and report.html.
    Modes {
        /// Model: s1, s, s3, s2, sharp1971 (Sharp's 1971 motorcycle on its own parameters,
        /// whatever --params says) or benchmark; several comma separated.
        #[arg(long, value_delimiter = ',', required = true)]
        model: Vec<String>,
        /// Speeds FROM:TO:STEP (m/s).
        #[arg(long)]
        speeds: String,
        /// Roll angle (deg) of the steady turn at each speed (s, s3, s2 only).
        #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
        roll: f64,
        /// Parameter file (TOML); the default set if absent.
        #[arg(long)]
        params: Option<PathBuf>,
        /// Speeds (m/s) for the mode-shape charts, comma separated; the first,
        /// middle and last of the sweep if absent.
        #[arg(long, value_delimiter = ',')]
        shapes_at: Option<Vec<f64>>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// The controller study (docs/SCENARIOS.md, "The controller problem") on one plant:
    /// the rider alone, the largest constant brake cap that does not fall, the MPC
    /// (and the MPC with S2 prediction); summary.json, a table, CSVs and plots.
    Mpc {
        #[command(flatten)]
        study: StudyArgs,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// The physical limit of a scenario on one plant by optimal control
    /// (docs/OPTIMAL.md): the most speed any controller with the loop's
    /// authority could take off without a fall, solved from the best constant
    /// cap's run and the MPC's; summary.json (the limit, its solver's figures,
    /// every start), a CSV and figures of the limit's run beside the best cap's
    /// and the MPC's, report.html. Needs IPOPT (coinor-libipopt-dev).
    Optimal {
        #[command(flatten)]
        study: StudyArgs,
        /// Runge-Kutta steps per control period in the transcription.
        #[arg(long, default_value_t = motodyn_optimal::limit::LimitSettings::default().substeps)]
        substeps: usize,
        /// IPOPT's iteration limit per solve.
        #[arg(long, default_value_t = 3000)]
        max_iter: usize,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
    /// An envelope campaign: the cases of a campaign file (TOML) x plants x
    /// controllers in parallel; results.jsonl as it goes, then results.csv,
    /// summary.json, summary.txt and maps.
    Campaign {
        /// Campaign file (TOML), e.g. campaigns/lowside-envelope.toml.
        file: PathBuf,
        /// Output directory (new, empty, or this campaign's with --resume).
        #[arg(long)]
        out: PathBuf,
        /// Threads (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Skip the runs already in DIR/results.jsonl (the campaign file must be
        /// unchanged).
        #[arg(long)]
        resume: bool,
        /// Run only case N (the `case` column of results.csv) with every plant
        /// and controller, and write the controller study's outputs for it
        /// (summary, a CSV per run, the figures) into DIR: the drill-down from a
        /// map cell to what happened.
        #[arg(long, value_name = "N", conflicts_with = "resume")]
        case: Option<usize>,
        /// Measure the controllers against the limit of another campaign's run
        /// in DIR (`kind = "limit"` there): the same cases on the same truth,
        /// checked by the rider's run in each case. The limit's rows join this
        /// campaign's as the controller `limit`, and every other row gets its
        /// fraction of it, as if solved here.
        #[arg(long, value_name = "DIR", conflicts_with = "case")]
        limit_from: Option<PathBuf>,
    },
    /// Write an FMI 2.0 Co-Simulation FMU: the plant (torques in), with
    /// --scenario the scenario plant (rider, brake demand, steering lock and
    /// wheel-lock guard inside; a controller's command in), or with
    /// --controller a controller (states in, command out). For Simulink,
    /// OpenModelica, Dymola, FMPy.
    Fmu {
        /// Plant model: s or s3 (for --controller, the plant class it is designed for).
        #[arg(long, default_value = "s")]
        model: String,
        /// Scenario file (TOML): the scenario plant; with --controller, the
        /// controller's scenario (the shipped reference lowside if absent).
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Controller settings (TOML), e.g. scenarios/mpc.toml: the controller FMU.
        #[arg(long)]
        controller: Option<PathBuf>,
        /// Which controller: mpc, lqr or lqr_scheduled.
        #[arg(long, default_value = "mpc")]
        kind: String,
        /// The plant FMU's default parameter file (packed beside the shipped sets).
        #[arg(long)]
        params: Option<PathBuf>,
        /// The FMU binary (libmotodyn_fmu.so); beside this executable if absent.
        #[arg(long)]
        lib: Option<PathBuf>,
        /// The archive, DIR/<modelIdentifier>.fmu.
        #[arg(long)]
        out: PathBuf,
    },
    /// Rebuild DIR/report.html from the results in DIR (the output directory of
    /// lowside, mpc, modes or campaign): its summary.json and figures.
    Report {
        /// The results directory.
        dir: PathBuf,
    },
    /// The lowside scenario (docs/SCENARIOS.md): trim, rider, brake, fall, for each model;
    /// CSVs, summary.json and the plots of the paper's Figs. 10-16 into a directory.
    Lowside {
        /// Scenario file (TOML); the shipped reference lowside if absent.
        #[arg(long)]
        scenario: Option<PathBuf>,
        /// Models to run, comma separated (s, s3, s2); the scenario's list if absent.
        #[arg(long, value_delimiter = ',')]
        models: Option<Vec<String>>,
        /// Output directory.
        #[arg(long)]
        out: PathBuf,
    },
}

/// What a controller study runs on (`mpc`, `optimal`).
#[derive(clap::Args)]
struct StudyArgs {
    /// Scenario file (TOML); the shipped reference lowside if absent.
    #[arg(long)]
    scenario: Option<PathBuf>,
    /// Controller settings (TOML); the shipped scenarios/mpc.toml if absent.
    #[arg(long)]
    controller: Option<PathBuf>,
    /// Plant model: s3 or s.
    #[arg(long, default_value = "s3")]
    plant: String,
}

#[derive(Subcommand)]
enum ParamsAction {
    /// Load and validate a parameter file.
    Check {
        /// TOML file.
        file: PathBuf,
    },
    /// Print a parameter set as TOML.
    Show {
        /// The paper's literal loads (Zr = Zf) instead of the default static rear load.
        #[arg(long)]
        paper_load: bool,
    },
}

#[derive(Clone, Copy, ValueEnum)]
enum IntegratorArg {
    Dopri5,
    Rk4,
}

/// A study's scenario (the reference if none), MPC settings (the shipped
/// defaults if none) and plant (S3 or S).
fn study_inputs(
    args: &StudyArgs,
) -> Result<(Scenario, motodyn_control::settings::MpcSettings, ModelKind)> {
    let plant = &args.plant;
    let scn = match &args.scenario {
        Some(f) => Scenario::load(f)?,
        None => Scenario::reference(),
    };
    let settings = match &args.controller {
        Some(f) => motodyn_control::settings::MpcSettings::load(f)?,
        None => motodyn_control::settings::MpcSettings::default(),
    };
    let kind: ModelKind = plant.parse()?;
    if !matches!(kind, ModelKind::S3 | ModelKind::S) {
        bail!("--plant must be s3 or s, got `{plant}`");
    }
    Ok((scn, settings, kind))
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        // The error and its causes, each once (an error that prints its
        // source would otherwise show it twice).
        let mut msg = String::new();
        for cause in e.chain() {
            let c = cause.to_string();
            if !msg.contains(&c) {
                if !msg.is_empty() {
                    msg.push_str(": ");
                }
                msg.push_str(&c);
            }
        }
        eprintln!("error: {msg}");
        std::process::exit(1);
    }
}

fn load_params(path: &Option<PathBuf>) -> Result<Params> {
    Ok(match path {
        Some(p) => Params::load(p)?,
        None => Params::default(),
    })
}

fn parse_vec(what: &str, text: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = serde_json::from_str(text)
        .with_context(|| format!("--{what} must be a JSON array of numbers, got `{text}`"))?;
    Ok(v)
}

/// `straight:V[:PHI]` or a JSON array.
fn parse_state(text: &str, kind: ModelKind, p: &Params) -> Result<Vec<f64>> {
    if let Some(rest) = text.strip_prefix("straight:") {
        let parts: Vec<&str> = rest.split(':').collect();
        let v: f64 = parts[0]
            .parse()
            .with_context(|| format!("speed in `{text}`"))?;
        let phi: f64 = match parts.get(1) {
            Some(s) => s.parse().with_context(|| format!("roll in `{text}`"))?,
            None => 0.0,
        };
        if kind == ModelKind::Benchmark {
            return Ok(vec![phi, 0.0, 0.0, 0.0]);
        }
        if matches!(kind, ModelKind::S1 | ModelKind::Sharp1971) {
            let mut x = vec![0.0; NX1];
            x[0] = phi;
            return Ok(x);
        }
        return Ok(state::straight_running(p, v, phi).iter().copied().collect());
    }
    parse_vec("state", text)
}

/// `motodyn simulate` of a linear lateral model (S1, sharp1971): one input, tau.
fn sim_lateral<M: Model<NX1, 1>>(
    m: &M,
    x: &[f64],
    tau: f64,
    trw: f64,
    settings: &Settings,
    out: &Path,
) -> Result<String> {
    if trw != 0.0 {
        bail!(
            "model {} has one input, tau; --trw is not accepted",
            m.name()
        );
    }
    let x0 = fixed::<NX1>("state", x)?;
    let tr = simulate(
        m,
        &x0,
        [0.0; 3],
        &ConstantInput(SVector::<f64, 1>::new(tau)),
        settings,
    )?;
    write_csv(m, &tr, out)?;
    Ok(describe(&tr))
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Params {
            action: ParamsAction::Check { file },
        } => {
            let p = Params::load(&file)?;
            println!(
                "{}: ok ({} parameters, all rules hold)",
                file.display(),
                p.fields().len()
            );
            Ok(())
        }
        Command::Params {
            action: ParamsAction::Show { paper_load },
        } => {
            let p = if paper_load {
                Params::paper_load()
            } else {
                Params::default()
            };
            print!("{}", p.to_toml_string());
            Ok(())
        }
        Command::Rhs {
            model,
            state,
            input,
            params,
            x1,
        } => {
            let kind: ModelKind = model.parse()?;
            let p = load_params(&params)?;
            let x = parse_state(&state, kind, &p)?;
            let u = parse_vec("input", &input)?;
            let m = AnyModel::new(kind, p, x1)?;
            let dx = m.rhs_checked(&x, &u)?;
            let out = serde_json::json!({ "model": m.name(), "state_names": m.state_names(), "dxdt": dx });
            println!("{}", serde_json::to_string(&out)?);
            Ok(())
        }
        Command::Simulate {
            model,
            state,
            params,
            tau,
            trw,
            x1,
            t_end,
            dt,
            integrator,
            tol,
            step,
            fall_deg,
            out,
        } => {
            let kind: ModelKind = model.parse()?;
            let p = load_params(&params)?;
            let x = parse_state(&state, kind, &p)?;
            let integrator = match integrator {
                IntegratorArg::Dopri5 => motodyn::sim::dopri5(tol),
                IntegratorArg::Rk4 => Integrator::Rk4 { h: step },
            };
            let settings = motodyn::sim::settings(integrator, t_end, dt, fall_deg)
                .map_err(|e| anyhow::anyhow!("--t-end / --dt: {e}"))?;
            writable_file(&out)?;
            let m = AnyModel::new(kind, p, x1)?;
            let u = [tau, trw];
            let summary = match &m {
                AnyModel::S(s) => sim13(s, &x, u, &settings, &out)?,
                AnyModel::S3(s) => sim13(s, &x, u, &settings, &out)?,
                AnyModel::S2(s) => sim13(s, &x, u, &settings, &out)?,
                AnyModel::S1(s) => sim_lateral(s, &x, tau, trw, &settings, &out)?,
                AnyModel::Sharp1971(s) => sim_lateral(s, &x, tau, trw, &settings, &out)?,
                AnyModel::Benchmark(b) => {
                    if trw != 0.0 {
                        bail!(
                            "the benchmark bicycle's inputs are roll and steer torques; --trw is not accepted (--tau is the steer torque)"
                        );
                    }
                    let x0 = fixed::<4>("state", &x)?;
                    let tr = simulate(
                        b,
                        &x0,
                        [0.0; 3],
                        &ConstantInput(SVector::<f64, 2>::new(0.0, tau)),
                        &settings,
                    )?;
                    write_csv(b, &tr, &out)?;
                    describe(&tr)
                }
            };
            println!("{summary}; wrote {}", out.display());
            Ok(())
        }
        Command::Modes {
            model,
            speeds,
            roll,
            params,
            shapes_at,
            out,
        } => {
            writable_dir(&out)?;
            let kinds = model
                .iter()
                .map(|m| m.trim().parse::<ModelKind>())
                .collect::<std::result::Result<Vec<_>, _>>()?;
            let p = load_params(&params)?;
            let vs = modes::parse_speeds(&speeds).map_err(anyhow::Error::msg)?;
            let mut sweeps = Vec::new();
            for kind in kinds {
                let bar = indicatif::ProgressBar::hidden();
                bar.set_length(vs.len() as u64);
                let start = std::time::Instant::now();
                let sweep = modes::run(kind, p.clone(), &vs, roll.to_radians(), |done, _| {
                    // Show a bar only for sweeps that take longer than a second.
                    if bar.is_hidden() && start.elapsed().as_secs_f64() > 1.0 {
                        bar.set_draw_target(indicatif::ProgressDrawTarget::stderr());
                    }
                    bar.set_position(done as u64);
                })?;
                bar.finish_and_clear();
                print!("{}", modes::report(&sweep));
                sweeps.push(sweep);
            }
            let shapes =
                shapes_at.unwrap_or_else(|| vec![vs[0], vs[vs.len() / 2], vs[vs.len() - 1]]);
            let mut inputs = vec![motodyn::record::Input::new(
                "the parameters",
                params.as_deref(),
                p.to_toml_string(),
            )];
            if sweeps.iter().any(|s| s.model == "sharp1971") {
                inputs.push(motodyn::record::Input::new(
                    "Sharp's parameters (model sharp1971)",
                    Some(Path::new("params/sharp1971.toml")),
                    motodyn_model::params::SHARP1971_TOML.to_string(),
                ));
            }
            let files = modes::write_study(&sweeps, &out, &shapes, inputs)?;
            println!("wrote {} files into {}", files.len(), out.display());
            Ok(())
        }
        Command::Fmu {
            model,
            scenario,
            controller,
            kind,
            params,
            lib,
            out,
        } => {
            let choice = match kind.as_str() {
                "mpc" => motodyn_fmu::ControllerChoice::Mpc,
                "lqr" => motodyn_fmu::ControllerChoice::Lqr,
                "lqr_scheduled" => motodyn_fmu::ControllerChoice::LqrScheduled,
                other => bail!("--kind must be mpc, lqr or lqr_scheduled, got `{other}`"),
            };
            if controller.is_none() && kind != "mpc" {
                bail!("--kind needs --controller");
            }
            if params.is_some() && (scenario.is_some() || controller.is_some()) {
                bail!("--params is for the plant FMU; a scenario names its own parameters");
            }
            let req = motodyn::fmu::FmuRequest {
                model: model.parse()?,
                scenario,
                controller,
                choice,
                params,
                lib,
                out: out.clone(),
            };
            let w = motodyn::fmu::write(&req)?;
            println!(
                "wrote {} ({:?} FMU `{}`, {} variables, GUID {}, {} bytes)",
                out.display(),
                w.kind,
                w.model_identifier,
                w.variables,
                w.guid,
                w.bytes
            );
            Ok(())
        }
        Command::Report { dir } => {
            let (path, missing) = motodyn::report::write(&dir)?;
            for m in &missing {
                eprintln!("warning: figure missing: {}", dir.join(m).display());
            }
            println!("wrote {}", path.display());
            Ok(())
        }
        Command::Mpc { study, out } => {
            writable_dir(&out)?;
            let (scn, settings, kind) = study_inputs(&study)?;
            let plant = &study.plant;
            let caps: Vec<f64> = (1..=20).map(|k| 10.0 * k as f64).collect();
            println!(
                "{}: plant {}, prediction {:?}",
                scn.name, plant, settings.mpc.prediction_model
            );
            let entries = mpc::study(&scn, kind, &settings, &caps)?;
            let files = mpc::write_outputs(&scn, Some(&settings), &entries, &out)?;
            println!("\n{}", mpc::table(&entries));
            println!("wrote {} files into {}", files.len(), out.display());
            Ok(())
        }
        Command::Optimal {
            study,
            substeps,
            max_iter,
            out,
        } => {
            writable_dir(&out)?;
            let (scn, settings, kind) = study_inputs(&study)?;
            let plant = &study.plant;
            if substeps == 0 {
                bail!("--substeps must be at least 1");
            }
            let opts = motodyn::optimal::OptimalOptions {
                substeps,
                max_iter,
                ..Default::default()
            };
            println!("{}: the limit on plant {plant}", scn.name);
            let (limit, entries) = motodyn::optimal::study(&scn, kind, &settings, &opts)?;
            let files =
                mpc::write_outputs_with_limit(&scn, Some(&settings), &entries, &out, Some(&limit))?;
            println!("\n{}", mpc::table(&entries));
            println!(
                "limit: speed drop {:.4} m/s (bound {:.4}; replayed {}), {} from the {} run, {} iterations, {:.1} s",
                limit.speed_drop_mps,
                limit.relaxed_speed_drop_mps,
                limit
                    .replay_speed_drop_mps
                    .map_or("-".into(), |v| format!("{v:.4}")),
                limit.status,
                limit.start,
                limit.iterations,
                limit.solve_s
            );
            println!("wrote {} files into {}", files.len(), out.display());
            Ok(())
        }
        Command::Campaign {
            file,
            out,
            threads,
            resume,
            case,
            limit_from,
        } => {
            if threads == Some(0) {
                bail!("--threads must be at least 1");
            }
            let mut c = motodyn::campaign::Campaign::load(&file)?;
            // Checked before anything runs: the same cases, no limit of its own.
            let external = limit_from
                .as_deref()
                .map(|d| motodyn::campaign::runner::external_limit(&c, d))
                .transpose()?;
            if let Some(k) = case {
                writable_dir(&out)?;
                let (setup, entries) = motodyn::campaign::runner::case_entries(&c, k)?;
                let values: Vec<String> = c
                    .axis_paths()
                    .iter()
                    .zip(&c.cases[k])
                    .map(|(p, v)| format!("{p} = {v}"))
                    .collect();
                println!("{}: case {k} ({})", c.file.name, values.join(", "));
                print!("{}", motodyn::mpc::table(&entries));
                let written = motodyn::mpc::write_outputs(&setup.scenario, None, &entries, &out)?;
                println!("wrote {} files into {}", written.len(), out.display());
                return Ok(());
            }
            let units = c.cases.len() * c.file.plants.len() * c.controllers.len();
            println!(
                "{}: {} cases x {} plants x {} controllers = {units} runs",
                c.file.name,
                c.cases.len(),
                c.file.plants.len(),
                c.controllers.len()
            );
            let t = std::time::Instant::now();
            // Ctrl-C: no new run starts, those under way finish and are logged,
            // then exit 130 with how to resume; a second Ctrl-C exits at once.
            let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
            let flag = stop.clone();
            let _ = ctrlc::set_handler(move || {
                if flag.swap(true, std::sync::atomic::Ordering::SeqCst) {
                    std::process::exit(130);
                }
                eprintln!("\nstopping: the runs under way finish and are written...");
            });
            let mut rows = match motodyn::campaign::runner::run(
                &c,
                &out,
                motodyn::campaign::runner::Options {
                    threads,
                    resume,
                    progress: true,
                    stop: Some(stop),
                },
            ) {
                Err(e @ motodyn::Error::Interrupted { .. }) => {
                    eprintln!(
                        "{e}:\n  motodyn campaign {} --out {} --resume",
                        file.display(),
                        out.display()
                    );
                    std::process::exit(130);
                }
                other => other?,
            };
            let compute = t.elapsed().as_secs_f64();
            if let Some(limit) = external {
                motodyn::campaign::runner::join_limit(&mut c, &mut rows, limit)?;
            }
            let summary = motodyn::campaign::report::write_all(&c, &rows, &out)?;
            print!("{}", motodyn::campaign::summary::summary_table(&summary));
            println!(
                "{} rows in {compute:.1} s; wrote results.csv, summary.json, summary.txt, maps, report.html into {}",
                rows.len(),
                out.display()
            );
            Ok(())
        }
        Command::Lowside {
            scenario,
            models,
            out,
        } => {
            writable_dir(&out)?;
            let mut scn = match &scenario {
                Some(f) => Scenario::load(f)?,
                None => Scenario::reference(),
            };
            if let Some(list) = models {
                scn.models = list
                    .iter()
                    .map(|m| m.trim().parse::<ModelKind>())
                    .collect::<std::result::Result<_, _>>()?;
                scn.validate()?;
            }
            println!("{}: {}", scn.name, scn.description);
            let result = lowside::run(&scn, |r| println!("{}", r.progress_line()))?;
            let files = lowside::write_outputs(&result, &out)?;
            println!("\n{}", result.table());
            println!("wrote {} files into {}", files.len(), out.display());
            Ok(())
        }
    }
}

fn fixed<const N: usize>(what: &'static str, v: &[f64]) -> Result<SVector<f64, N>> {
    if v.len() != N {
        return Err(motodyn_model::ModelError::Dimension {
            what,
            expected: N,
            got: v.len(),
        }
        .into());
    }
    Ok(SVector::<f64, N>::from_column_slice(v))
}

/// Fail before any computation if `path` cannot be written (its directory is made).
fn writable_file(path: &Path) -> Result<()> {
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .map_err(|e| anyhow::anyhow!("cannot write --out {}: {e}", path.display()))?;
    }
    std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .open(path)
        .map_err(|e| anyhow::anyhow!("cannot write --out {}: {e}", path.display()))?;
    Ok(())
}

/// Fail before any computation if files cannot be written into the directory `dir`.
fn writable_dir(dir: &Path) -> Result<()> {
    let probe = dir.join(".motodyn-write-probe");
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&probe, b""))
        .and_then(|()| std::fs::remove_file(&probe))
        .map_err(|e| anyhow::anyhow!("cannot write into --out {}: {e}", dir.display()))
}

fn sim13<M: Model<NX, NU>>(
    m: &M,
    x: &[f64],
    u: [f64; 2],
    settings: &Settings,
    out: &Path,
) -> Result<String> {
    let x0 = fixed::<NX>("state", x)?;
    let tr = simulate(
        m,
        &x0,
        [0.0; 3],
        &ConstantInput(SVector::<f64, NU>::from(u)),
        settings,
    )?;
    write_csv(m, &tr, out)?;
    Ok(describe(&tr))
}

fn describe<const A: usize, const B: usize>(tr: &Trajectory<A, B>) -> String {
    let how = match &tr.outcome {
        Outcome::Completed => format!("completed at t = {} s", tr.t.last().copied().unwrap_or(0.0)),
        Outcome::Fell { t } => format!("fell (|phi| reached the fall angle) at t = {t:.6} s"),
        Outcome::Stopped { event, t } => format!("stopped by event `{event}` at t = {t:.6} s"),
    };
    format!(
        "{}: {how}, {} samples, {} steps ({} rejected)",
        tr.model,
        tr.t.len(),
        tr.stats.accepted,
        tr.stats.rejected
    )
}

fn write_csv<M: Model<A, B>, const A: usize, const B: usize>(
    m: &M,
    tr: &Trajectory<A, B>,
    out: &Path,
) -> Result<()> {
    motodyn_analysis::table::Table::from_trajectory(m, tr).write_csv(out)?;
    Ok(())
}
