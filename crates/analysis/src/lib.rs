//! # motodyn-analysis
//!
//! Reports and plots for the motodyn runs:
//!
//! - [`table`]: column tables (name, unit, values) written as CSV with a
//!   `name [unit]` header, built from a simulated trajectory or by hand;
//! - [`plot`]: line figures of one or more stacked panels sharing the x axis, several
//!   series per panel with a legend, written as PNG and SVG;
//! - [`text`]: fixed-width text tables for the terminal;
//! - [`html`]: one self-contained HTML page per study (inline CSS and SVG, no
//!   script, written atomically).
//!
//! Plots are headless: the DejaVu Sans font is compiled in (the `dejavu` crate) and
//! registered with plotters' `ab_glyph` text renderer, so no system font lookup
//! (fontconfig, freetype) happens and a clean machine renders the same files.
#![warn(missing_docs)]

pub mod error;
pub mod heatmap;
pub mod html;
pub mod plot;
pub mod table;
pub mod text;

pub use error::{AnalysisError, Result};
