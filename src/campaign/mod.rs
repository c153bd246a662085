//! Envelope campaigns: a base scenario, plants, controllers and axes that vary
//! the scenario and the parameters, expanded into cases by a design (full grid or
//! random samples), run in parallel (`runner`), summarized and mapped (`report`).
//!
//! A campaign file (TOML, unknown keys rejected, every rule checked before any
//! run, errors naming the field):
//!
//! ```toml
//! name = "lowside-envelope"
//! scenario = "lowside"            # shipped ("lowside", "lowside-paper-load") or a path
//! plants = ["s"]
//! [[controllers]]
//! kind = "rider"                  # rider, fixed_cap (caps), best_cap (caps), mpc, lqr
//! [[controllers]]
//! kind = "fixed_cap"
//! caps = [70.0]                   # N m, one controller per cap
//! [[controllers]]
//! kind = "best_cap"               # the largest holding cap, in hindsight, per case:
//! caps = { from = 10.0, to = 200.0, resolution = 1.0 }  # by bisection (a list is scanned)
//! [[controllers]]
//! kind = "mpc"
//! settings = "mpc"                # shipped "mpc" or a path (relative to the campaign file)
//! [[axes]]
//! path = "turn.speed"             # or turn.roll, brake.peak, brake.ramp, road.friction,
//! range = [25.0, 50.0]            # any scenario field (rider.k_phi, ...) or parameter
//! steps = 6                       # (params.mass.mr, ...); or values = [...]
//! [design]
//! kind = "grid"                   # or "random" with samples, seed, latin = true/false
//! [[maps]]
//! x = "turn.roll"
//! y = "turn.speed"
//! ```
//!
//! Axis paths: `brake.peak` scales the demand so that its largest |torque| is
//! this value (N m, positive); `brake.ramp` moves the knots from the start of
//! braking (the last zero knot before the peak) to the peak so that they take this
//! long (s), the later knots shifted with the peak; `road.friction` scales the
//! magic formula's `dx` and `dy` (both tyres). Any other path is a numeric field of
//! the scenario file, or of the parameter file under `params.`.
//!
//! Truth and belief: without a `[controller]` section in the scenario, these axes
//! change the plant and the controllers' nominal model together (omniscient
//! controllers, as before). With one, they change the plant alone, and
//! `controller.road_friction` (the friction scale the controllers assume),
//! `controller.mass_scale`, `controller.cornering_stiffness_scale` and
//! `controller.params.*` (their nominal parameters) change the belief; an axis
//! under `controller.` adds the section to a base scenario without one. The best
//! cap in hindsight always knows the truth.

pub mod maps;
pub mod report;
pub mod runner;
pub mod summary;

use crate::error::{Error, Result};
use motodyn_control::Controller;
use motodyn_control::lqr::Schedule;
use motodyn_control::settings::MpcSettings;
use motodyn_model::scenario::Scenario;
use motodyn_model::{ModelKind, Params};
use motodyn_mpc::builtin::ControllerKind;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The campaign file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CampaignFile {
    /// Short name.
    pub name: String,
    /// One line on what it is.
    #[serde(default)]
    pub description: String,
    /// The base scenario: "lowside", "lowside-paper-load" or a TOML path relative to
    /// the campaign file.
    pub scenario: String,
    /// Plants: "s", "s3" (or "s2").
    pub plants: Vec<ModelKind>,
    /// Controllers.
    pub controllers: Vec<ControllerEntry>,
    /// What varies.
    pub axes: Vec<Axis>,
    /// How the cases are drawn.
    pub design: Design,
    /// Pairs of axes to map.
    #[serde(default)]
    pub maps: Vec<MapPair>,
    /// A controller label every other controller is compared with in the
    /// summary (as with the best cap): where it holds, and its brake ratio.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<String>,
}

/// A controller of the campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum ControllerEntry {
    /// The rider alone.
    Rider {},
    /// A constant brake cap per torque (N m).
    FixedCap {
        /// Caps (N m, positive).
        caps: Vec<f64>,
    },
    /// The largest cap that keeps the bike up, found in hindsight per case: of a
    /// list (every cap run, as `motodyn mpc` does), or of a range searched by
    /// bisection (`caps = { from = 10.0, to = 1500.0, resolution = 1.0 }`).
    BestCap {
        /// Caps (N m, positive): a list, or a range with its resolution.
        caps: crate::mpc::Caps,
    },
    /// The MPC.
    Mpc {
        /// "mpc" (the shipped `scenarios/mpc.toml`) or a path.
        #[serde(default = "shipped_mpc")]
        settings: String,
        /// Its name in results and maps (default "mpc" with the shipped
        /// settings, else `mpc_<index>`).
        #[serde(default)]
        label: Option<String>,
        /// Designed from the plant's true parameters, whatever the scenario's
        /// `[controller]` section says (default false).
        #[serde(default)]
        oracle: bool,
    },
    /// The LQR (weights from an MPC settings file).
    Lqr {
        /// "mpc" (the shipped `scenarios/mpc.toml`) or a path.
        #[serde(default = "shipped_mpc")]
        settings: String,
        /// Re-designed every step (`true`) or once at the trim.
        #[serde(default)]
        scheduled: bool,
        /// Its name in results and maps (default "lqr" / "lqr_scheduled" with
        /// the shipped settings, else with `_<index>`).
        #[serde(default)]
        label: Option<String>,
        /// Designed from the plant's true parameters (default false).
        #[serde(default)]
        oracle: bool,
    },
    /// The physical limit by optimal control (docs/OPTIMAL.md): the most speed
    /// any controller with the loop's authority could take off without a fall,
    /// knowing everything in advance, solved per case from the best cap's run
    /// and ridden again in the closed loop. With it every other row gets
    /// `fraction_of_limit`. Plants S and S3 only.
    Limit {
        /// Runge-Kutta steps per control period (default 10).
        #[serde(default = "limit_substeps")]
        substeps: usize,
        /// IPOPT's iteration limit per solve (default 3000).
        #[serde(default = "limit_max_iter")]
        max_iter: usize,
        /// The runs each case's solve starts from, each solved and the best
        /// kept: `best_cap`, `mpc` (default `["best_cap"]`).
        #[serde(default = "limit_starts")]
        starts: Vec<crate::optimal::LimitStart>,
    },
}

fn limit_substeps() -> usize {
    crate::optimal::OptimalOptions::default().substeps
}

fn limit_max_iter() -> usize {
    crate::optimal::OptimalOptions::default().max_iter
}

fn limit_starts() -> Vec<crate::optimal::LimitStart> {
    crate::optimal::OptimalOptions::default().starts
}

fn shipped_mpc() -> String {
    "mpc".into()
}

/// One axis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Axis {
    /// What it varies (see the module's doc).
    pub path: String,
    /// The values (grid), or the values to draw from (random).
    pub values: Option<Vec<f64>>,
    /// `[a, b]` with `a < b`.
    pub range: Option<[f64; 2]>,
    /// Points of the range in a grid (both ends included).
    pub steps: Option<usize>,
    /// Random designs: "uniform" (default) over the range or the values, or
    /// "normal" with `mean` and `sd`, clipped to the range if there is one.
    pub distribution: Option<String>,
    /// Mean of a normal axis.
    pub mean: Option<f64>,
    /// Standard deviation of a normal axis.
    pub sd: Option<f64>,
}

/// The design.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Design {
    /// Full factorial over the axes (the last axis varies fastest).
    Grid {},
    /// Random samples.
    Random {
        /// Number of cases.
        samples: usize,
        /// Seed of the generator (ChaCha8): required, so that a campaign repeats.
        seed: Option<u64>,
        /// Latin hypercube over the ranges of uniform axes.
        #[serde(default)]
        latin: bool,
    },
}

/// A map: two axes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MapPair {
    /// Axis path on the x axis.
    pub x: String,
    /// Axis path on the y axis.
    pub y: String,
}

/// A loaded, checked campaign: the file, its base scenario and parameters, the
/// controllers with their settings, and the cases.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// The file.
    pub file: CampaignFile,
    /// Where it was read from.
    pub origin: String,
    /// SHA-256 of the file's text (hex): `--resume` refuses a changed file.
    pub hash: String,
    /// The file's text.
    pub text: String,
    /// The base scenario.
    pub scenario: Scenario,
    /// The base parameters.
    pub params: Params,
    /// The controllers, one per label, in order.
    pub controllers: Vec<(String, CampaignController)>,
    /// The cases: one value per axis.
    pub cases: Vec<Vec<f64>>,
}

/// Makes a fresh controller for each run (runs go in parallel).
pub type ControllerFactory = std::sync::Arc<dyn Fn() -> Box<dyn Controller + Send> + Send + Sync>;

/// A controller of a campaign, ready to build.
#[derive(Clone)]
pub enum CampaignController {
    /// A built-in controller.
    Builtin(Box<ControllerKind>),
    /// A built-in controller designed from the plant's true parameters whatever
    /// the scenario's `[controller]` section says (an oracle: with full-state
    /// settings it knows everything).
    Oracle(Box<ControllerKind>),
    /// The best cap in hindsight over these caps.
    BestCap(crate::mpc::Caps),
    /// The limit by optimal control.
    Limit(crate::optimal::OptimalOptions),
    /// Any controller: push `(label, CampaignController::Custom(factory))` onto
    /// [`Campaign::controllers`] before running.
    Custom(ControllerFactory),
}

impl std::fmt::Debug for CampaignController {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Builtin(k) => f.debug_tuple("Builtin").field(k).finish(),
            Self::Oracle(k) => f.debug_tuple("Oracle").field(k).finish(),
            Self::BestCap(c) => f.debug_tuple("BestCap").field(c).finish(),
            Self::Limit(o) => f.debug_tuple("Limit").field(o).finish(),
            Self::Custom(_) => f.write_str("Custom(..)"),
        }
    }
}

/// An MPC or LQR entry of the controller list: its label (given, or `name`
/// with the shipped settings, else `name_<index>`) and the controller (an
/// oracle if asked).
fn model_based(
    label: &Option<String>,
    settings: &str,
    name: &str,
    index: usize,
    oracle: bool,
    kind: ControllerKind,
) -> (String, CampaignController) {
    let label = match label {
        Some(l) => l.clone(),
        None if settings == "mpc" => name.to_string(),
        None => format!("{name}_{index}"),
    };
    let kind = Box::new(kind);
    let c = if oracle {
        CampaignController::Oracle(kind)
    } else {
        CampaignController::Builtin(kind)
    };
    (label, c)
}

fn bad(origin: &str, field: impl Into<String>, message: impl Into<String>) -> Error {
    Error::Campaign {
        path: origin.to_string(),
        field: field.into(),
        message: message.into(),
    }
}

fn load_settings(
    name: &str,
    base: Option<&Path>,
    origin: &str,
    field: &str,
) -> Result<MpcSettings> {
    if name == "mpc" {
        return Ok(MpcSettings::default());
    }
    let path = base.map_or_else(|| PathBuf::from(name), |b| b.join(name));
    if !path.exists() {
        return Err(bad(
            origin,
            field,
            format!("controller settings file {} does not exist", path.display()),
        ));
    }
    Ok(MpcSettings::load(&path)?)
}

impl Campaign {
    /// Read and check a campaign file.
    ///
    /// # Errors
    /// [`Error::Io`], [`Error::CampaignParse`], or [`Error::Campaign`] naming the
    /// field; a scenario, parameter or controller file that does not load.
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string(), path.parent())
    }

    /// Parse and check campaign text; `base` resolves relative paths.
    ///
    /// # Errors
    /// As [`Campaign::load`].
    pub fn from_toml_str(text: &str, origin: &str, base: Option<&Path>) -> Result<Self> {
        use sha2::Digest;
        let file: CampaignFile = toml::from_str(text).map_err(|e| Error::CampaignParse {
            path: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let hash = format!("{:x}", sha2::Sha256::digest(text.as_bytes()));
        let scenario = match file.scenario.as_str() {
            "lowside" => Scenario::reference(),
            "lowside-paper-load" => Scenario::paper_load(),
            p => {
                let path = base.map_or_else(|| PathBuf::from(p), |b| b.join(p));
                if !path.exists() {
                    return Err(bad(
                        origin,
                        "scenario",
                        format!("{} does not exist", path.display()),
                    ));
                }
                Scenario::load(path)?
            }
        };
        let params = scenario.load_params()?;
        if file.plants.is_empty() {
            return Err(bad(origin, "plants", "list at least one plant"));
        }
        for p in &file.plants {
            if !matches!(p, ModelKind::S | ModelKind::S3 | ModelKind::S2) {
                return Err(bad(
                    origin,
                    "plants",
                    format!("{p:?} is not a plant: use s, s3 or s2"),
                ));
            }
        }
        let mut controllers = Vec::new();
        if file.controllers.is_empty() {
            return Err(bad(origin, "controllers", "list at least one controller"));
        }
        for (i, c) in file.controllers.iter().enumerate() {
            let field = format!("controllers[{i}]");
            let caps_ok = |caps: &[f64]| -> Result<()> {
                if caps.is_empty() || caps.iter().any(|c| !(c.is_finite() && *c > 0.0)) {
                    return Err(bad(
                        origin,
                        format!("{field}.caps"),
                        "list caps, each finite and positive (N m)",
                    ));
                }
                Ok(())
            };
            match c {
                ControllerEntry::Rider {} => {
                    controllers.push((
                        "rider".to_string(),
                        CampaignController::Builtin(Box::new(ControllerKind::Rider)),
                    ));
                }
                ControllerEntry::FixedCap { caps } => {
                    caps_ok(caps)?;
                    for &cap in caps {
                        controllers.push((
                            format!("fixed_cap_{cap}"),
                            CampaignController::Builtin(Box::new(ControllerKind::FixedCap(cap))),
                        ));
                    }
                }
                ControllerEntry::BestCap { caps } => {
                    let caps = match caps {
                        crate::mpc::Caps::List(list) => {
                            caps_ok(list)?;
                            let mut list = list.clone();
                            list.sort_by(f64::total_cmp);
                            crate::mpc::Caps::List(list)
                        }
                        crate::mpc::Caps::Range(r) => {
                            if let Some(rule) = r.problem() {
                                return Err(bad(origin, format!("{field}.caps"), rule));
                            }
                            crate::mpc::Caps::Range(*r)
                        }
                    };
                    controllers.push(("best_cap".to_string(), CampaignController::BestCap(caps)));
                }
                ControllerEntry::Mpc {
                    settings,
                    label,
                    oracle,
                } => {
                    let s = load_settings(settings, base, origin, &format!("{field}.settings"))?;
                    controllers.push(model_based(
                        label,
                        settings,
                        "mpc",
                        i,
                        *oracle,
                        ControllerKind::Mpc(s),
                    ));
                }
                ControllerEntry::Lqr {
                    settings,
                    scheduled,
                    label,
                    oracle,
                } => {
                    let s = load_settings(settings, base, origin, &format!("{field}.settings"))?;
                    let sched = if *scheduled {
                        Schedule::EveryStep
                    } else {
                        Schedule::Fixed
                    };
                    let name = if *scheduled { "lqr_scheduled" } else { "lqr" };
                    controllers.push(model_based(
                        label,
                        settings,
                        name,
                        i,
                        *oracle,
                        ControllerKind::Lqr(s, sched),
                    ));
                }
                ControllerEntry::Limit {
                    substeps,
                    max_iter,
                    starts,
                } => {
                    if starts.is_empty()
                        || (1..starts.len()).any(|i| starts[..i].contains(&starts[i]))
                    {
                        return Err(bad(
                            origin,
                            format!("{field}.starts"),
                            "list each start once, at least one: \"best_cap\", \"mpc\"",
                        ));
                    }
                    if !(1..=100).contains(substeps) {
                        return Err(bad(
                            origin,
                            format!("{field}.substeps"),
                            "Runge-Kutta steps per control period: 1 to 100",
                        ));
                    }
                    if *max_iter == 0 {
                        return Err(bad(
                            origin,
                            format!("{field}.max_iter"),
                            "an iteration limit of at least 1",
                        ));
                    }
                    if let Some(p) = file
                        .plants
                        .iter()
                        .find(|p| !matches!(p, ModelKind::S | ModelKind::S3))
                    {
                        return Err(bad(
                            origin,
                            format!("{field}.kind"),
                            format!(
                                "the limit is posed on plants s and s3, and the campaign lists {}",
                                crate::mpc::model_name(*p)
                            ),
                        ));
                    }
                    controllers.push((
                        "limit".to_string(),
                        CampaignController::Limit(crate::optimal::OptimalOptions {
                            substeps: *substeps,
                            max_iter: *max_iter,
                            starts: starts.clone(),
                            ..Default::default()
                        }),
                    ));
                }
            }
        }
        for (i, (label, _)) in controllers.iter().enumerate() {
            if controllers[..i].iter().any(|(l, _)| l == label) {
                return Err(bad(
                    origin,
                    "controllers",
                    format!("`{label}` is listed twice"),
                ));
            }
        }
        if let Some(r) = &file.reference
            && !controllers.iter().any(|(l, _)| l == r)
        {
            return Err(bad(
                origin,
                "reference",
                format!("`{r}` is not one of the controllers' labels"),
            ));
        }
        if file.axes.is_empty() {
            return Err(bad(origin, "axes", "list at least one axis"));
        }
        for (i, a) in file.axes.iter().enumerate() {
            check_axis(a, i, &file.design, origin)?;
            if file.axes[..i].iter().any(|b| b.path == a.path) {
                return Err(bad(
                    origin,
                    format!("axes[{i}].path"),
                    format!("`{}` is varied twice", a.path),
                ));
            }
            // The path must name a numeric field: try it on the base.
            let probe = a
                .values
                .as_ref()
                .and_then(|v| v.first().copied())
                .or(a.range.map(|r| r[0]))
                .or(a.mean);
            if let Some(v) = probe {
                apply(&scenario, &params, &[(a.path.as_str(), v)])
                    .map_err(|m| bad(origin, format!("axes[{i}].path"), m))?;
            }
        }
        for (i, m) in file.maps.iter().enumerate() {
            for (side, p) in [("x", &m.x), ("y", &m.y)] {
                if !file.axes.iter().any(|a| &a.path == p) {
                    return Err(bad(
                        origin,
                        format!("maps[{i}].{side}"),
                        format!("`{p}` is not an axis of the campaign"),
                    ));
                }
            }
            if m.x == m.y {
                return Err(bad(origin, format!("maps[{i}]"), "x and y must differ"));
            }
        }
        let cases = expand(&file, origin)?;
        // Every case must give a valid scenario and parameter set.
        for (k, case) in cases.iter().enumerate() {
            let assign: Vec<(&str, f64)> = file
                .axes
                .iter()
                .map(|a| a.path.as_str())
                .zip(case.iter().copied())
                .collect();
            apply(&scenario, &params, &assign).map_err(|m| {
                // The axes' values that made the case, so the message names the
                // file's fields as well as the derived one.
                let values: Vec<String> = file
                    .axes
                    .iter()
                    .enumerate()
                    .zip(case)
                    .map(|((i, a), v)| format!("axes[{i}] {} = {v}", a.path))
                    .collect();
                bad(origin, format!("case {k} ({})", values.join(", ")), m)
            })?;
        }
        Ok(Self {
            file,
            origin: origin.to_string(),
            hash,
            text: text.to_string(),
            scenario,
            params,
            controllers,
            cases,
        })
    }

    /// The axis paths, in order.
    pub fn axis_paths(&self) -> Vec<&str> {
        self.file.axes.iter().map(|a| a.path.as_str()).collect()
    }

    /// The scenario and parameter sets of case `k`.
    ///
    /// # Errors
    /// `k` out of range, or the case does not apply (checked at load).
    pub fn case(&self, k: usize) -> Result<Setup> {
        let case = self.cases.get(k).ok_or_else(|| {
            bad(
                &self.origin,
                "case",
                format!("no case {k}: the campaign has {}", self.cases.len()),
            )
        })?;
        let assign: Vec<(&str, f64)> = self
            .axis_paths()
            .into_iter()
            .zip(case.iter().copied())
            .collect();
        let mut setup = apply(&self.scenario, &self.params, &assign)
            .map_err(|m| bad(&self.origin, format!("case {k}"), m))?;
        if let Some(s) = setup.scenario.sensors.as_mut() {
            s.seed = case_seed(s.seed, k);
        }
        Ok(setup)
    }
}

/// The sensors' seed of case `k` from the scenario's: SplitMix64 of the pair, so
/// that every case has its own noise and biases, the same for any thread count
/// and on every rerun.
pub fn case_seed(seed: u64, k: usize) -> u64 {
    let mut z = seed ^ (k as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15);
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

fn check_axis(a: &Axis, i: usize, design: &Design, origin: &str) -> Result<()> {
    let f = |name: &str| format!("axes[{i}].{name}");
    if let Some(v) = &a.values
        && (v.is_empty() || v.iter().any(|x| !x.is_finite()))
    {
        return Err(bad(
            origin,
            f("values"),
            "list at least one value, each finite",
        ));
    }
    if let Some([lo, hi]) = a.range
        && !(lo.is_finite() && hi.is_finite() && lo < hi)
    {
        return Err(bad(
            origin,
            f("range"),
            format!("[{lo}, {hi}]: need finite a < b"),
        ));
    }
    if a.steps == Some(0) {
        return Err(bad(origin, f("steps"), "must be at least 1"));
    }
    if a.values.is_some() && (a.range.is_some() || a.steps.is_some()) {
        return Err(bad(
            origin,
            f("values"),
            "give values or range (with steps), not both",
        ));
    }
    let normal = match a.distribution.as_deref() {
        None | Some("uniform") => false,
        Some("normal") => true,
        Some(d) => {
            return Err(bad(
                origin,
                f("distribution"),
                format!("`{d}`: use uniform or normal"),
            ));
        }
    };
    match design {
        Design::Grid {} => {
            if a.values.is_none() && (a.range.is_none() || a.steps.is_none()) {
                return Err(bad(
                    origin,
                    f("steps"),
                    "a grid axis needs values, or range with steps",
                ));
            }
            if a.distribution.is_some() {
                return Err(bad(
                    origin,
                    f("distribution"),
                    "only random designs draw from distributions",
                ));
            }
        }
        Design::Random { .. } => {
            if normal {
                match (a.mean, a.sd) {
                    (Some(m), Some(s)) if m.is_finite() && s.is_finite() && s > 0.0 => {}
                    _ => {
                        return Err(bad(
                            origin,
                            f("sd"),
                            "a normal axis needs a finite mean and sd > 0",
                        ));
                    }
                }
            } else if a.values.is_none() && a.range.is_none() {
                return Err(bad(
                    origin,
                    f("range"),
                    "a uniform axis needs a range or values",
                ));
            }
        }
    }
    Ok(())
}

/// The grid points of an axis.
fn grid_values(a: &Axis) -> Vec<f64> {
    match (&a.values, a.range, a.steps) {
        (Some(v), _, _) => v.clone(),
        (None, Some([lo, hi]), Some(1)) => vec![0.5 * (lo + hi)],
        (None, Some([lo, hi]), Some(n)) => (0..n)
            .map(|k| lo + (hi - lo) * k as f64 / (n - 1) as f64)
            .collect(),
        _ => Vec::new(),
    }
}

fn expand(file: &CampaignFile, origin: &str) -> Result<Vec<Vec<f64>>> {
    match &file.design {
        Design::Grid {} => {
            let mut cases = vec![Vec::new()];
            for a in &file.axes {
                let vals = grid_values(a);
                cases = cases
                    .into_iter()
                    .flat_map(|c| {
                        vals.iter().map(move |v| {
                            let mut c = c.clone();
                            c.push(*v);
                            c
                        })
                    })
                    .collect();
            }
            if cases.len() > 100_000 {
                return Err(bad(
                    origin,
                    "design",
                    format!("{} cases: more than 100000", cases.len()),
                ));
            }
            Ok(cases)
        }
        Design::Random {
            samples,
            seed,
            latin,
        } => {
            let Some(seed) = seed else {
                return Err(bad(
                    origin,
                    "design.seed",
                    "a random design needs a seed, so that it repeats",
                ));
            };
            if *samples == 0 || *samples > 100_000 {
                return Err(bad(origin, "design.samples", "must be 1 to 100000"));
            }
            let n = *samples;
            let mut rng = ChaCha8Rng::seed_from_u64(*seed);
            let mut columns = Vec::new();
            for a in &file.axes {
                let col: Vec<f64> = if a.distribution.as_deref() == Some("normal") {
                    let d = Normal::new(a.mean.unwrap_or(0.0), a.sd.unwrap_or(1.0))
                        .map_err(|e| bad(origin, format!("axis {}", a.path), e.to_string()))?;
                    (0..n)
                        .map(|_| {
                            let v = d.sample(&mut rng);
                            a.range.map_or(v, |[lo, hi]| v.clamp(lo, hi))
                        })
                        .collect()
                } else if let Some(vals) = &a.values {
                    (0..n)
                        .map(|_| vals[rng.random_range(0..vals.len())])
                        .collect()
                } else {
                    let [lo, hi] = a.range.unwrap_or([0.0, 1.0]);
                    if *latin {
                        // One sample per stratum, strata shuffled.
                        let mut perm: Vec<usize> = (0..n).collect();
                        for i in (1..n).rev() {
                            perm.swap(i, rng.random_range(0..=i));
                        }
                        perm.iter()
                            .map(|&k| lo + (hi - lo) * (k as f64 + rng.random::<f64>()) / n as f64)
                            .collect()
                    } else {
                        (0..n)
                            .map(|_| lo + (hi - lo) * rng.random::<f64>())
                            .collect()
                    }
                };
                columns.push(col);
            }
            Ok((0..n)
                .map(|k| columns.iter().map(|c| c[k]).collect())
                .collect())
        }
    }
}

fn set_json(
    v: &mut serde_json::Value,
    path: &str,
    parts: &[&str],
    x: f64,
) -> std::result::Result<(), String> {
    let mut cur = v;
    for (k, p) in parts.iter().enumerate() {
        cur = cur
            .get_mut(*p)
            .ok_or_else(|| format!("`{path}`: no field `{}`", parts[..=k].join(".")))?;
    }
    if !cur.is_number() {
        return Err(format!("`{path}` is not a number"));
    }
    *cur = serde_json::json!(x);
    Ok(())
}

/// One case's scenario and the two parameter sets of its runs.
#[derive(Debug, Clone, PartialEq)]
pub struct Setup {
    /// The scenario.
    pub scenario: Scenario,
    /// The plant's parameters: the truth.
    pub plant: Params,
    /// The controller's nominal parameters ([`Scenario::nominal_params`], with
    /// the `controller.params.*` axes): the plant's own when the scenario has no
    /// `[controller]` section and no axis names one.
    pub nominal: Params,
}

/// Apply axis values to a base scenario and parameter set; the results are
/// validated.
///
/// Without a `[controller]` section (and no `controller.*` axis), `road.friction`
/// and `params.*` change the plant and the controller's nominal model together
/// (an omniscient controller). With one, they change the plant alone;
/// `controller.road_friction` and `controller.params.*` change the belief (an
/// axis under `controller.` adds the section if the base has none).
///
/// # Errors
/// An unknown path, a field that is not a number, a value that breaks a rule of
/// the scenario or parameter file (the message names it).
pub fn apply(
    base: &Scenario,
    params: &Params,
    assign: &[(&str, f64)],
) -> std::result::Result<Setup, String> {
    let mut sj = serde_json::to_value(base).map_err(|e| e.to_string())?;
    let mut pj = serde_json::to_value(params).map_err(|e| e.to_string())?;
    let mut brake_peak = None;
    let mut brake_ramp = None;
    let mut belief: Vec<(&str, f64)> = Vec::new();
    for &(path, x) in assign {
        let parts: Vec<&str> = path.split('.').collect();
        if parts.first() == Some(&"controller") && sj.get("controller").is_none() {
            sj["controller"] = serde_json::to_value(motodyn_model::scenario::Belief::default())
                .map_err(|e| e.to_string())?;
        }
        match path {
            "brake.peak" => brake_peak = Some(x),
            "brake.ramp" => brake_ramp = Some(x),
            "road.friction" => scale_friction(&mut pj, x)?,
            "controller.road_friction" => sj["controller"]["road_friction"] = serde_json::json!(x),
            _ if parts.starts_with(&["controller", "params"]) => belief.push((path, x)),
            _ if parts.first() == Some(&"params") => set_json(&mut pj, path, &parts[1..], x)?,
            _ => set_json(&mut sj, path, &parts, x)?,
        }
    }
    let mut s: Scenario = serde_json::from_value(sj).map_err(|e| format!("scenario: {e}"))?;
    s.base_dir = base.base_dir.clone();
    if let Some(peak) = brake_peak {
        if !(peak.is_finite() && peak > 0.0) {
            return Err(format!("brake.peak = {peak}: must be positive (N m)"));
        }
        let m = s.brake.torques.iter().fold(0.0f64, |a, t| a.max(t.abs()));
        if m == 0.0 {
            return Err("brake.peak: the base scenario does not brake".into());
        }
        for t in &mut s.brake.torques {
            *t *= peak / m;
        }
    }
    if let Some(ramp) = brake_ramp {
        if !(ramp.is_finite() && ramp > 0.0) {
            return Err(format!("brake.ramp = {ramp}: must be positive (s)"));
        }
        let (ts, vs) = (&mut s.brake.times, &s.brake.torques);
        let k = (0..vs.len()).fold(0, |b, i| if vs[i].abs() > vs[b].abs() { i } else { b });
        let j = (0..k)
            .rev()
            .find(|&i| vs[i] == 0.0)
            .unwrap_or(k.saturating_sub(1));
        if j == k {
            return Err("brake.ramp: the base brake profile has no knot before its peak".into());
        }
        let (tj, tk) = (ts[j], ts[k]);
        let shift = tj + ramp - tk;
        for (i, t) in ts.iter_mut().enumerate().skip(j + 1) {
            *t = if i <= k {
                tj + (*t - tj) * ramp / (tk - tj)
            } else {
                *t + shift
            };
        }
    }
    s.validate().map_err(|e| e.to_string())?;
    let p: Params = serde_json::from_value(pj).map_err(|e| format!("params: {e}"))?;
    p.validate().map_err(|e| e.to_string())?;
    let nominal = match &s.controller {
        None => p.clone(),
        Some(b) => {
            let base = s.belief_base_params().map_err(|e| e.to_string())?;
            let mut nj = serde_json::to_value(base).map_err(|e| e.to_string())?;
            for &(path, x) in &belief {
                let parts: Vec<&str> = path.split('.').collect();
                set_json(&mut nj, path, &parts[2..], x)?;
            }
            let mut n: Params =
                serde_json::from_value(nj).map_err(|e| format!("controller.params: {e}"))?;
            b.scale(&mut n);
            n.validate()
                .map_err(|e| format!("controller.params: {e}"))?;
            n
        }
    };
    Ok(Setup {
        scenario: s,
        plant: p,
        nominal,
    })
}

/// Scale the magic formula's `dx` and `dy` (both tyres) of a parameter set's
/// serde form.
fn scale_friction(pj: &mut serde_json::Value, x: f64) -> std::result::Result<(), String> {
    for f in ["dx", "dy"] {
        let v = pj["magic_formula"][f]
            .as_f64()
            .ok_or("magic_formula has no dx/dy")?;
        pj["magic_formula"][f] = serde_json::json!(v * x);
    }
    Ok(())
}
