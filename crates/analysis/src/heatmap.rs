//! Heatmaps over two axes: one coloured cell per (x, y) pair of values, the value
//! written in the cell, a colour bar with the scale's range, PNG and SVG. Cells
//! without a value are grey with a label (e.g. "no turn").
//!
//! ```no_run
//! use motodyn_analysis::heatmap::{Heatmap, Scale};
//! let map = Heatmap {
//!     title: "falls".into(),
//!     x_label: "roll [deg]".into(),
//!     y_label: "speed [m/s]".into(),
//!     x: vec![25.0, 35.0],
//!     y: vec![30.0, 40.0],
//!     cells: vec![Some(0.0), Some(1.0), None, Some(0.5)],
//!     empty_label: "no turn".into(),
//!     range: (0.0, 1.0),
//!     scale: Scale::Risk,
//!     bar_label: "fraction of cases that fall".into(),
//! };
//! map.write("out/falls".as_ref())?;
//! # Ok::<(), motodyn_analysis::AnalysisError>(())
//! ```

use crate::error::{AnalysisError, Result, ensure_parent};
use crate::plot::{FONT, colormap, register_bundled_font};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

/// The colour scale of a heatmap.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Viridis, low to high.
    Viridis,
    /// Green (0, safe) through yellow to red (1).
    Risk,
}

impl Scale {
    /// The colour at `t` in [0, 1].
    pub fn color(self, t: f64) -> RGBColor {
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        match self {
            Self::Viridis => colormap(t),
            Self::Risk => {
                let (a, b, f) = if t < 0.5 {
                    ((26, 152, 80), (254, 224, 139), t * 2.0)
                } else {
                    ((254, 224, 139), (215, 48, 39), t * 2.0 - 1.0)
                };
                let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
                RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
            }
        }
    }
}

/// A heatmap.
#[derive(Debug, Clone, PartialEq)]
pub struct Heatmap {
    /// Title.
    pub title: String,
    /// x axis label.
    pub x_label: String,
    /// y axis label.
    pub y_label: String,
    /// The x values of the columns, in order.
    pub x: Vec<f64>,
    /// The y values of the rows, in order.
    pub y: Vec<f64>,
    /// Cell values, row by row (`cells[j * x.len() + i]` at `(x[i], y[j])`).
    pub cells: Vec<Option<f64>>,
    /// The label of a cell without a value.
    pub empty_label: String,
    /// The value range the colours span (the same for maps to compare).
    pub range: (f64, f64),
    /// The colour scale.
    pub scale: Scale,
    /// The colour bar's label.
    pub bar_label: String,
}

fn fmt_value(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && !(0.01..10_000.0).contains(&a) {
        format!("{v:.2e}")
    } else if (v - v.round()).abs() < 1e-9 {
        format!("{v:.0}")
    } else {
        format!("{v:.2}")
    }
}

impl Heatmap {
    /// Write `<stem>.png` and `<stem>.svg`; returns both paths.
    ///
    /// # Errors
    /// No cells, a cell count that is not `x.len() * y.len()`, an empty range, or a
    /// file that cannot be written.
    pub fn write(&self, stem: &Path) -> Result<[PathBuf; 2]> {
        let data = |message: String| AnalysisError::Data {
            what: format!("heatmap {}", stem.display()),
            message,
        };
        if self.x.is_empty() || self.y.is_empty() {
            return Err(data("a heatmap needs at least one row and column".into()));
        }
        if self.cells.len() != self.x.len() * self.y.len() {
            return Err(data(format!(
                "{} cells for {} x {} values",
                self.cells.len(),
                self.x.len(),
                self.y.len()
            )));
        }
        if !(self.range.0.is_finite() && self.range.1.is_finite() && self.range.1 > self.range.0) {
            return Err(data(format!("colour range {:?} is empty", self.range)));
        }
        register_bundled_font()?;
        ensure_parent(stem)?;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        let size = (
            (160 + 90 * self.x.len() as u32).clamp(560, 1400),
            (170 + 60 * self.y.len() as u32).clamp(400, 1000),
        );
        for (path, is_png) in [(&png, true), (&svg, false)] {
            let result = if is_png {
                self.draw(BitMapBackend::new(path, size).into_drawing_area())
            } else {
                self.draw(SVGBackend::new(path, size).into_drawing_area())
            };
            result.map_err(|message| AnalysisError::Plot {
                path: path.display().to_string(),
                message,
            })?;
        }
        Ok([png, svg])
    }

    fn draw<DB: DrawingBackend>(
        &self,
        root: DrawingArea<DB, Shift>,
    ) -> std::result::Result<(), String>
    where
        DB::ErrorType: 'static,
    {
        let e = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
        root.fill(&WHITE).map_err(e)?;
        let root = root
            .titled(&self.title, (FONT, 22).into_font().style(FontStyle::Bold))
            .map_err(e)?;
        let (w, _) = root.dim_in_pixel();
        let (main, bar) = root.split_horizontally(w.saturating_sub(110));
        let (nx, ny) = (self.x.len(), self.y.len());
        let mut chart = ChartBuilder::on(&main)
            .margin(10)
            .x_label_area_size(50)
            .y_label_area_size(75)
            .build_cartesian_2d(-0.5..nx as f64 - 0.5, -0.5..ny as f64 - 0.5)
            .map_err(e)?;
        let label_at = |vals: &[f64], v: f64| {
            let k = v.round();
            if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < vals.len() {
                fmt_value(vals[k as usize])
            } else {
                String::new()
            }
        };
        let xs = self.x.clone();
        let ys = self.y.clone();
        let xfmt = move |v: &f64| label_at(&xs, *v);
        let yfmt = move |v: &f64| label_at(&ys, *v);
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(2 * nx + 1)
            .y_labels(2 * ny + 1)
            .x_label_formatter(&xfmt)
            .y_label_formatter(&yfmt)
            .x_desc(self.x_label.as_str())
            .y_desc(self.y_label.as_str())
            .label_style((FONT, 14))
            .axis_desc_style((FONT, 16))
            .draw()
            .map_err(e)?;
        let (lo, hi) = self.range;
        for j in 0..ny {
            for i in 0..nx {
                let (x0, y0) = (i as f64 - 0.5, j as f64 - 0.5);
                let cell = self.cells[j * nx + i];
                let (fill, text) = match cell {
                    Some(v) if v.is_finite() => {
                        (self.scale.color((v - lo) / (hi - lo)), fmt_value(v))
                    }
                    _ => (RGBColor(200, 200, 200), self.empty_label.clone()),
                };
                chart
                    .draw_series([Rectangle::new(
                        [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                        fill.filled(),
                    )])
                    .map_err(e)?;
                chart
                    .draw_series([Rectangle::new(
                        [(x0, y0), (x0 + 1.0, y0 + 1.0)],
                        WHITE.stroke_width(1),
                    )])
                    .map_err(e)?;
                let dark =
                    (fill.0 as f64 * 0.3 + fill.1 as f64 * 0.59 + fill.2 as f64 * 0.11) < 110.0;
                let style = (FONT, 13)
                    .into_font()
                    .color(if dark { &WHITE } else { &BLACK })
                    .pos(plotters::style::text_anchor::Pos::new(
                        plotters::style::text_anchor::HPos::Center,
                        plotters::style::text_anchor::VPos::Center,
                    ));
                chart
                    .draw_series([Text::new(text, (i as f64, j as f64), style)])
                    .map_err(e)?;
            }
        }
        // Colour bar.
        let (_, bh) = bar.dim_in_pixel();
        let top = 20i32;
        let bottom = bh as i32 - 60;
        let n = 50;
        for k in 0..n {
            let f0 = k as f64 / n as f64;
            let ya = bottom - ((bottom - top) as f64 * (f0 + 1.0 / n as f64)) as i32;
            let yb = bottom - ((bottom - top) as f64 * f0) as i32;
            bar.draw(&Rectangle::new(
                [(10, ya), (35, yb)],
                self.scale.color(f0).filled(),
            ))
            .map_err(e)?;
        }
        let font = (FONT, 13).into_font();
        bar.draw(&Text::new(fmt_value(hi), (40, top - 6), font.clone()))
            .map_err(e)?;
        bar.draw(&Text::new(fmt_value(lo), (40, bottom - 8), font.clone()))
            .map_err(e)?;
        bar.draw(&Text::new(
            self.bar_label.clone(),
            (10, bottom + 14),
            (FONT, 12).into_font(),
        ))
        .map_err(e)?;
        root.present().map_err(e)?;
        Ok(())
    }
}
