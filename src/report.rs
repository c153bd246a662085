//! `report.html`: one self-contained page per study, built from the study's
//! results directory alone (`summary.json` and the SVGs beside it), so that
//! `motodyn report DIR` rebuilds exactly what the study wrote.
//!
//! [`write()`] reads the [`RunRecord`](crate::record::RunRecord) at the head of
//! `summary.json` and hands the file to the study's own page
//! ([`crate::lowside`], [`crate::mpc`], [`crate::modes`], [`crate::campaign`]).
//! It stands above the studies; the pieces they share are in [`crate::record`].

use crate::error::Result;
use crate::record::{Kind, read_summary, write_page};
use std::path::{Path, PathBuf};

/// Build `DIR/report.html` from the results in `dir`, by the study its
/// `summary.json` names. Returns its path and the figures that were missing.
///
/// # Errors
/// No `summary.json`, a truncated or foreign one, one of another version that
/// does not read; the page cannot be written.
pub fn write(dir: &Path) -> Result<(PathBuf, Vec<String>)> {
    let summary = read_summary(dir)?;
    match summary.1.kind {
        Kind::Lowside => write_page(dir, summary, crate::lowside::report),
        Kind::ControllerStudy => write_page(dir, summary, crate::mpc::report),
        Kind::Modes => write_page(dir, summary, crate::modes::report_page),
        Kind::Campaign => write_page(dir, summary, crate::campaign::report::report),
    }
}
