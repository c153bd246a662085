//! What every study records and every report page shares: the [`RunRecord`]
//! at the head of each `summary.json` (what kind of study, the command line,
//! motodyn's version and git revision, the date, the inputs as run in full
//! with their SHA-256, the figures in the order the page shows them), the
//! pieces of a page every study uses ([`what_was_run`], [`figures`]), and the
//! writing of `summary.json` and of `report.html` ([`write_report`]).
//!
//! It stands below the studies: they use it, it uses none of them. The
//! dispatch by kind ([`crate::report`]) stands above them.

use crate::error::{Error, Result};
use motodyn_analysis::html::{Page, utc};
use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};
use std::path::{Path, PathBuf};

/// motodyn's version (the package's).
pub const VERSION: &str = env!("CARGO_PKG_VERSION");

/// The git revision motodyn was built from, when it was built in a git
/// checkout (build.rs).
pub const GIT_REVISION: Option<&str> = option_env!("MOTODYN_GIT_REVISION");

/// Which study a results directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// `motodyn lowside`.
    Lowside,
    /// `motodyn mpc`, `motodyn campaign --case`, the examples.
    ControllerStudy,
    /// `motodyn modes`.
    Modes,
    /// `motodyn campaign`.
    Campaign,
}

/// One input of a study, in full.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Input {
    /// What it is ("the scenario as run", "the plant's parameters").
    pub what: String,
    /// The file it was read from, when there was one.
    pub path: Option<String>,
    /// SHA-256 of `text` (hex).
    pub sha256: String,
    /// The text.
    pub text: String,
}

impl Input {
    /// An input with its hash.
    pub fn new(what: &str, path: Option<&Path>, text: String) -> Self {
        let sha = Sha256::digest(text.as_bytes());
        Self {
            what: what.to_string(),
            path: path.map(|p| p.display().to_string()),
            sha256: sha.iter().map(|b| format!("{b:02x}")).collect(),
            text,
        }
    }
}

/// A scenario's inputs as run: the scenario, and the parameter set it names
/// (when it loads).
pub fn scenario_inputs(scenario: &motodyn_model::scenario::Scenario) -> Vec<Input> {
    let mut inputs = vec![Input::new(
        "the scenario as run",
        None,
        scenario.to_toml_string(),
    )];
    if let Ok(params) = scenario.load_params() {
        inputs.push(Input::new(
            &format!("the plant's parameters, {}", scenario.params),
            None,
            params.to_toml_string(),
        ));
    }
    inputs
}

/// A figure of the report: an SVG file of the results directory.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FigureRef {
    /// File name, relative to the results directory.
    pub file: String,
    /// What to look for in it.
    pub caption: String,
    /// Figures of one group are shown side by side (a campaign's maps of
    /// every controller).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub group: Option<String>,
}

/// What was run: the head of every `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Which study.
    pub kind: Kind,
    /// motodyn's version.
    pub motodyn: String,
    /// motodyn's git revision, when known.
    pub git_revision: Option<String>,
    /// The command line.
    pub command: Vec<String>,
    /// When (UTC).
    pub date: String,
    /// The inputs as run.
    pub inputs: Vec<Input>,
    /// The figures, in the report's order.
    pub figures: Vec<FigureRef>,
}

impl RunRecord {
    /// This process's record of a study with these inputs (no figures yet).
    pub fn new(kind: Kind, inputs: Vec<Input>) -> Self {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        Self {
            kind,
            motodyn: VERSION.to_string(),
            git_revision: GIT_REVISION.map(str::to_string),
            command: std::env::args().collect(),
            date: utc(secs),
            inputs,
            figures: Vec::new(),
        }
    }

    /// Add the figures: each SVG among `written`, captioned by `caption` from
    /// its file stem.
    pub fn add_figures(
        &mut self,
        dir: &Path,
        written: &[PathBuf],
        caption: impl Fn(&str) -> String,
    ) {
        for p in written {
            if p.extension().is_some_and(|e| e == "svg") {
                let rel = p.strip_prefix(dir).unwrap_or(p);
                let stem = p.file_stem().and_then(|s| s.to_str()).unwrap_or("");
                self.figures.push(FigureRef {
                    file: rel.to_string_lossy().replace('\\', "/"),
                    caption: caption(stem),
                    group: None,
                });
            }
        }
    }
}

/// The "What was run" section: the command, version, revision and date,
/// `rows` beside them; each input collapsed, with its SHA-256.
pub fn what_was_run(p: &mut Page, run: &RunRecord, rows: Vec<Vec<String>>) {
    p.heading("What was run");
    let mut table = vec![
        vec!["command".into(), run.command.join(" ")],
        vec!["motodyn".into(), run.motodyn.clone()],
        vec![
            "git revision".into(),
            run.git_revision.clone().unwrap_or_else(|| "unknown".into()),
        ],
        vec!["date".into(), run.date.clone()],
    ];
    table.extend(rows);
    p.table(&["what", "value"], &table);
    if run.motodyn != VERSION {
        p.paragraph(&format!(
            "These results were written by motodyn {}; this page by motodyn {VERSION}.",
            run.motodyn
        ));
    }
    for i in &run.inputs {
        let from = i
            .path
            .as_deref()
            .map_or(String::new(), |f| format!(", from {f}"));
        p.details(&format!("{}{from} (SHA-256 {})", i.what, i.sha256), &i.text);
    }
}

/// The figures of `figs` that match `keep`, inlined from `dir`; a figure whose
/// file is missing or holds no SVG is named on the page instead. Returns the
/// missing files.
pub fn figures(
    p: &mut Page,
    dir: &Path,
    figs: &[FigureRef],
    keep: impl Fn(&FigureRef) -> bool,
) -> Vec<String> {
    let mut missing = Vec::new();
    for f in figs.iter().filter(|f| keep(f)) {
        if let Err(e) = p.figure_file(&dir.join(&f.file), &f.caption) {
            p.missing(&f.file, &e.to_string());
            missing.push(f.file.clone());
        }
    }
    missing
}

/// A study's `summary.json` as read: its path, its record, and the whole file
/// as JSON.
pub type Summary = (PathBuf, RunRecord, serde_json::Value);

/// The results file of `dir`, its record and the rest of it as JSON.
///
/// # Errors
/// `dir` is not a directory; its `summary.json` is missing, not JSON, or has
/// no readable `"run"` record.
pub fn read_summary(dir: &Path) -> Result<Summary> {
    let path = dir.join("summary.json");
    let bad = |message: String| Error::Report {
        path: path.display().to_string(),
        message,
    };
    if !dir.is_dir() {
        return Err(Error::Report {
            path: dir.display().to_string(),
            message: "not a directory of results".into(),
        });
    }
    let text = std::fs::read_to_string(&path).map_err(|e| {
        bad(if e.kind() == std::io::ErrorKind::NotFound {
            "not found: this is not the output directory of a motodyn study (lowside, mpc, modes, campaign)".into()
        } else {
            e.to_string()
        })
    })?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| {
        bad(if e.is_eof() {
            format!("ends early ({e}): the file is truncated; rerun the study")
        } else {
            format!("not valid JSON: {e}")
        })
    })?;
    let run = value.get("run").ok_or_else(|| {
        bad("has no \"run\" record: written by a motodyn older than its reports, or not by motodyn; rerun the study".into())
    })?;
    let run: RunRecord = serde_json::from_value(run.clone())
        .map_err(|e| bad(format!("its \"run\" record does not read: {e}")))?;
    Ok((path, run, value))
}

/// The study's own summary out of its `summary.json`, typed.
///
/// # Errors
/// It does not read as this motodyn's (another version's file, or edited).
pub fn typed<T: serde::de::DeserializeOwned>(
    path: &Path,
    run: &RunRecord,
    value: serde_json::Value,
) -> Result<T> {
    serde_json::from_value(value).map_err(|e| Error::Report {
        path: path.display().to_string(),
        message: if run.motodyn == VERSION {
            format!("does not read as a {:?} summary: {e}", run.kind)
        } else {
            format!(
                "written by motodyn {}, which this motodyn {VERSION} cannot read ({e}); rerun the study with this version",
                run.motodyn
            )
        },
    })
}

/// Build `DIR/report.html` from the results in `dir` with the study's page
/// builder `page` (each study's `report`), from its `summary.json` as read
/// back, so that the page shows exactly what the file holds (written through
/// a temporary file and renamed: never a half-written page). Returns its path
/// and the figures that were missing.
///
/// # Errors
/// No `summary.json`, a truncated or foreign one, one of another version that
/// does not read; the page cannot be written.
pub fn write_report<T: serde::de::DeserializeOwned>(
    dir: &Path,
    page: impl FnOnce(&Path, &RunRecord, T) -> (Page, Vec<String>),
) -> Result<(PathBuf, Vec<String>)> {
    write_page(dir, read_summary(dir)?, page)
}

/// [`write_report`] with `summary.json` already read ([`read_summary`]), so
/// that a caller that looked at its record first reads the file once.
///
/// # Errors
/// The summary does not read as the page's; the page cannot be written.
pub fn write_page<T: serde::de::DeserializeOwned>(
    dir: &Path,
    (path, run, value): Summary,
    page: impl FnOnce(&Path, &RunRecord, T) -> (Page, Vec<String>),
) -> Result<(PathBuf, Vec<String>)> {
    let (page, missing) = page(dir, &run, typed(&path, &run, value)?);
    let out = dir.join("report.html");
    page.write(&out)?;
    Ok((out, missing))
}

/// Write `summary.json` (pretty, with a final newline).
///
/// # Errors
/// It cannot be written.
pub fn write_json(path: &Path, value: &impl Serialize) -> Result<()> {
    let json = serde_json::to_string_pretty(value).map_err(|e| Error::Report {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    std::fs::write(path, json + "\n").map_err(|source| Error::Io {
        path: path.display().to_string(),
        source,
    })
}
