//! Line figures: stacked panels sharing the x axis, a legend, PNG and SVG.
//!
//! ```no_run
//! use motodyn_analysis::plot::{Figure, Panel, Series};
//! let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.1).collect();
//! let y: Vec<f64> = t.iter().map(|t| t.sin()).collect();
//! let fig = Figure::new("A sine", "time [s]")
//!     .panel(Panel::new("y [-]").series(Series::new("sin", t, y)));
//! fig.write("out/sine".as_ref())?; // out/sine.png and out/sine.svg
//! # Ok::<(), motodyn_analysis::AnalysisError>(())
//! ```

use crate::error::{AnalysisError, Result, ensure_parent};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The font family name the figures use; registered from the bundled DejaVu Sans.
pub const FONT: &str = "sans-serif";

/// Register the bundled font with plotters once per process.
///
/// # Errors
/// The bundled font does not parse (a build problem).
pub fn register_bundled_font() -> Result<()> {
    static DONE: OnceLock<std::result::Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT, FontStyle::Normal, dejavu::sans::regular())
            .map_err(|_| "the bundled DejaVu Sans font does not parse".to_string())?;
        plotters::style::register_font(FONT, FontStyle::Bold, dejavu::sans::bold())
            .map_err(|_| "the bundled DejaVu Sans Bold font does not parse".to_string())
    })
    .clone()
    .map_err(|message| AnalysisError::Plot {
        path: "<font>".to_string(),
        message,
    })
}

/// Colours of the series, in order (colour-blind-safe, after Okabe and Ito).
pub const PALETTE: [RGBColor; 7] = [
    RGBColor(0, 114, 178),   // blue
    RGBColor(213, 94, 0),    // vermillion
    RGBColor(0, 158, 115),   // green
    RGBColor(204, 121, 167), // purple
    RGBColor(230, 159, 0),   // orange
    RGBColor(86, 180, 233),  // sky blue
    RGBColor(0, 0, 0),       // black
];

/// One line.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// Legend label.
    pub label: String,
    /// x values.
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// Index into [`PALETTE`] (default: the series' position in the panel).
    pub color: Option<usize>,
    /// Dashed line.
    pub dashed: bool,
}

impl Series {
    /// A solid line.
    pub fn new(label: impl Into<String>, x: Vec<f64>, y: Vec<f64>) -> Self {
        Self {
            label: label.into(),
            x,
            y,
            color: None,
            dashed: false,
        }
    }

    /// With a fixed palette colour.
    pub fn color(mut self, index: usize) -> Self {
        self.color = Some(index);
        self
    }

    /// Dashed.
    pub fn dashed(mut self) -> Self {
        self.dashed = true;
        self
    }
}

/// One panel: a y label and its series.
#[derive(Debug, Clone, PartialEq)]
pub struct Panel {
    /// y axis label (with unit).
    pub y_label: String,
    /// Lines.
    pub series: Vec<Series>,
    /// Shaded x intervals `(from, to)` (e.g. the braking window).
    pub bands: Vec<(f64, f64)>,
    /// Fixed y range instead of the data's.
    pub y_range: Option<(f64, f64)>,
    /// Scatter points with a colour each.
    pub markers: Vec<Markers>,
    /// Text at data coordinates.
    pub notes: Vec<(f64, f64, String)>,
    /// Grouped bars over categories (the x axis then counts categories).
    pub bars: Option<Bars>,
    /// A horizontal line at this y (e.g. zero).
    pub hline: Option<f64>,
    /// Where the legend goes.
    pub legend: Corner,
}

/// A corner of a panel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Corner {
    /// Upper left (default).
    #[default]
    UpperLeft,
    /// Upper right.
    UpperRight,
    /// Lower left.
    LowerLeft,
    /// Lower right.
    LowerRight,
}

/// Scatter points, each with its colour.
#[derive(Debug, Clone, PartialEq)]
pub struct Markers {
    /// x values.
    pub x: Vec<f64>,
    /// y values.
    pub y: Vec<f64>,
    /// One colour per point.
    pub colors: Vec<RGBColor>,
    /// Radius in pixels.
    pub size: u32,
}

/// Grouped bars: for each category, one bar per group.
#[derive(Debug, Clone, PartialEq)]
pub struct Bars {
    /// Category names (x tick labels).
    pub categories: Vec<String>,
    /// Groups: legend label and one value per category.
    pub groups: Vec<(String, Vec<f64>)>,
}

/// A perceptually ordered colour for `t` in [0, 1] (viridis, by linear interpolation
/// of nine control points).
pub fn colormap(t: f64) -> RGBColor {
    const C: [(u8, u8, u8); 9] = [
        (68, 1, 84),
        (71, 44, 122),
        (59, 81, 139),
        (44, 113, 142),
        (33, 144, 141),
        (39, 173, 129),
        (92, 200, 99),
        (170, 220, 50),
        (253, 231, 37),
    ];
    let t = if t.is_finite() {
        t.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = t * (C.len() - 1) as f64;
    let k = (x.floor() as usize).min(C.len() - 2);
    let f = x - k as f64;
    let mix = |a: u8, b: u8| (a as f64 + (b as f64 - a as f64) * f).round() as u8;
    RGBColor(
        mix(C[k].0, C[k + 1].0),
        mix(C[k].1, C[k + 1].1),
        mix(C[k].2, C[k + 1].2),
    )
}

impl Panel {
    /// An empty panel.
    pub fn new(y_label: impl Into<String>) -> Self {
        Self {
            y_label: y_label.into(),
            series: Vec::new(),
            bands: Vec::new(),
            y_range: None,
            markers: Vec::new(),
            notes: Vec::new(),
            bars: None,
            hline: None,
            legend: Corner::UpperLeft,
        }
    }

    /// Put the legend in a corner.
    pub fn legend(mut self, c: Corner) -> Self {
        self.legend = c;
        self
    }

    /// Add scatter points.
    pub fn markers(mut self, m: Markers) -> Self {
        self.markers.push(m);
        self
    }

    /// Add a text note at `(x, y)`.
    pub fn note(mut self, x: f64, y: f64, text: impl Into<String>) -> Self {
        self.notes.push((x, y, text.into()));
        self
    }

    /// Grouped bars.
    pub fn bars(mut self, b: Bars) -> Self {
        self.bars = Some(b);
        self
    }

    /// A horizontal reference line.
    pub fn hline(mut self, y: f64) -> Self {
        self.hline = Some(y);
        self
    }

    /// Add a series.
    pub fn series(mut self, s: Series) -> Self {
        self.series.push(s);
        self
    }

    /// Add a shaded band.
    pub fn band(mut self, from: f64, to: f64) -> Self {
        self.bands.push((from, to));
        self
    }

    /// Fix the y range.
    pub fn y_range(mut self, lo: f64, hi: f64) -> Self {
        self.y_range = Some((lo, hi));
        self
    }
}

/// A figure of stacked panels.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// x axis label (with unit), shown under the last panel.
    pub x_label: String,
    /// Panels, top to bottom.
    pub panels: Vec<Panel>,
    /// Width in pixels.
    pub width: u32,
    /// Height of one panel in pixels.
    pub panel_height: u32,
    /// Same scale on x and y (a trajectory in the ground plane).
    pub equal_aspect: bool,
    /// Fixed x range instead of the data's.
    pub x_range: Option<(f64, f64)>,
}

impl Figure {
    /// A figure with no panels, 1000 px wide, 400 px per panel.
    pub fn new(title: impl Into<String>, x_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            panels: Vec::new(),
            width: 1000,
            panel_height: 400,
            equal_aspect: false,
            x_range: None,
        }
    }

    /// Fix the x range.
    pub fn with_x_range(mut self, lo: f64, hi: f64) -> Self {
        self.x_range = Some((lo, hi));
        self
    }

    /// Add a panel.
    pub fn panel(mut self, p: Panel) -> Self {
        self.panels.push(p);
        self
    }

    /// Same scale on both axes.
    pub fn equal_aspect(mut self) -> Self {
        self.equal_aspect = true;
        self
    }

    /// Size of the image.
    pub fn size(&self) -> (u32, u32) {
        let n = self.panels.len().max(1) as u32;
        (self.width, self.panel_height * n + 50)
    }

    /// Write `<stem>.png` and `<stem>.svg`; returns both paths.
    ///
    /// # Errors
    /// No panels, mismatched series, no finite data, or a file that cannot be written.
    pub fn write(&self, stem: &Path) -> Result<[PathBuf; 2]> {
        self.check(stem)?;
        register_bundled_font()?;
        ensure_parent(stem)?;
        let png = stem.with_extension("png");
        let svg = stem.with_extension("svg");
        let size = self.size();
        {
            let root = BitMapBackend::new(&png, size).into_drawing_area();
            self.draw(root).map_err(|message| AnalysisError::Plot {
                path: png.display().to_string(),
                message,
            })?;
        }
        {
            let root = SVGBackend::new(&svg, size).into_drawing_area();
            self.draw(root).map_err(|message| AnalysisError::Plot {
                path: svg.display().to_string(),
                message,
            })?;
        }
        Ok([png, svg])
    }

    fn check(&self, stem: &Path) -> Result<()> {
        let data = |message: String| AnalysisError::Data {
            what: format!("plot {}", stem.display()),
            message,
        };
        if self.panels.is_empty() {
            return Err(data("a figure needs at least one panel".into()));
        }
        for p in &self.panels {
            for s in &p.series {
                if s.x.len() != s.y.len() {
                    return Err(data(format!(
                        "series `{}` has {} x and {} y values",
                        s.label,
                        s.x.len(),
                        s.y.len()
                    )));
                }
            }
            for m in &p.markers {
                if m.x.len() != m.y.len() || m.x.len() != m.colors.len() {
                    return Err(data("markers need as many x, y and colours".into()));
                }
            }
            if let Some(b) = &p.bars
                && b.groups.iter().any(|(_, v)| v.len() != b.categories.len())
            {
                return Err(data("each bar group needs one value per category".into()));
            }
            let finite =
                |x: &[f64], y: &[f64]| x.iter().zip(y).any(|(x, y)| x.is_finite() && y.is_finite());
            if p.bars.is_none()
                && !p.series.iter().any(|s| finite(&s.x, &s.y))
                && !p.markers.iter().any(|m| finite(&m.x, &m.y))
            {
                return Err(data(format!("panel `{}` has no finite points", p.y_label)));
            }
        }
        Ok(())
    }

    fn data_x_range(&self) -> (f64, f64) {
        if let Some(r) = self.x_range {
            return r;
        }
        if let Some(b) = self.panels.iter().find_map(|p| p.bars.as_ref()) {
            return (-0.5, b.categories.len() as f64 - 0.5);
        }
        let xs = self.panels.iter().flat_map(|p| {
            p.series
                .iter()
                .flat_map(|s| s.x.iter().copied())
                .chain(p.markers.iter().flat_map(|m| m.x.iter().copied()))
        });
        let (lo, hi) = finite_range(xs);
        let pad = if self.panels.iter().any(|p| !p.markers.is_empty()) {
            0.04
        } else {
            0.0
        };
        pad_range(lo, hi, pad)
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
            .titled(&self.title, (FONT, 24).into_font().style(FontStyle::Bold))
            .map_err(e)?;
        let areas = root.split_evenly((self.panels.len(), 1));
        let (x0, x1) = self.data_x_range();
        let last = self.panels.len() - 1;
        for (k, (area, panel)) in areas.iter().zip(&self.panels).enumerate() {
            let (mut y0, mut y1) = match panel.y_range {
                Some(r) => r,
                None => {
                    let in_x = |x: &f64| x.is_finite() && *x >= x0 && *x <= x1;
                    let ys = panel
                        .series
                        .iter()
                        .flat_map(|s| {
                            s.x.iter()
                                .zip(&s.y)
                                .filter(|(x, _)| in_x(x))
                                .map(|(_, y)| *y)
                        })
                        .chain(panel.markers.iter().flat_map(|m| {
                            m.x.iter()
                                .zip(&m.y)
                                .filter(|(x, _)| in_x(x))
                                .map(|(_, y)| *y)
                        }))
                        .chain(panel.bars.iter().flat_map(|b| {
                            b.groups
                                .iter()
                                .flat_map(|(_, v)| v.iter().copied())
                                .chain([0.0])
                        }));
                    let (lo, hi) = finite_range(ys);
                    pad_range(lo, hi, 0.06)
                }
            };
            let (mut xa, mut xb) = (x0, x1);
            let x_area = if k == last { 55 } else { 35 };
            let y_area = 85;
            if self.equal_aspect {
                let (w, h) = area.dim_in_pixel();
                let pw = (w as f64 - y_area as f64 - 30.0).max(10.0);
                let ph = (h as f64 - x_area as f64 - 20.0).max(10.0);
                let (sx, sy) = ((xb - xa) / pw, (y1 - y0) / ph);
                if sx > sy {
                    let c = 0.5 * (y0 + y1);
                    y0 = c - 0.5 * sx * ph;
                    y1 = c + 0.5 * sx * ph;
                } else {
                    let c = 0.5 * (xa + xb);
                    xa = c - 0.5 * sy * pw;
                    xb = c + 0.5 * sy * pw;
                }
            }
            let mut chart = ChartBuilder::on(area)
                .margin_left(10)
                .margin_right(30)
                .margin_top(10)
                .x_label_area_size(x_area)
                .y_label_area_size(y_area)
                .build_cartesian_2d(xa..xb, y0..y1)
                .map_err(e)?;
            let (ystep, xstep) = ((y1 - y0) / 10.0, (xb - xa) / 10.0);
            let yfmt = move |v: &f64| tick(*v, ystep);
            let cats: Vec<String> = panel
                .bars
                .as_ref()
                .map(|b| b.categories.clone())
                .unwrap_or_default();
            let xfmt = move |v: &f64| {
                if cats.is_empty() {
                    tick(*v, xstep)
                } else {
                    let k = v.round();
                    if (v - k).abs() < 1e-6 && k >= 0.0 && (k as usize) < cats.len() {
                        cats[k as usize].clone()
                    } else {
                        String::new()
                    }
                }
            };
            let mut mesh = chart.configure_mesh();
            mesh.y_label_formatter(&yfmt)
                .x_label_formatter(&xfmt)
                .y_desc(panel.y_label.as_str())
                .label_style((FONT, 15))
                .axis_desc_style((FONT, 17))
                .max_light_lines(2)
                .light_line_style(RGBColor(240, 240, 240))
                .bold_line_style(RGBColor(205, 205, 205));
            if k == last {
                mesh.x_desc(self.x_label.as_str());
            }
            if let Some(b) = &panel.bars {
                mesh.x_labels(b.categories.len() * 2 + 1).disable_x_mesh();
            }
            mesh.draw().map_err(e)?;
            if let Some(yh) = panel.hline {
                chart
                    .draw_series(LineSeries::new(
                        [(xa, yh), (xb, yh)],
                        RGBColor(90, 90, 90).stroke_width(1),
                    ))
                    .map_err(e)?;
            }
            if let Some(b) = &panel.bars {
                let ng = b.groups.len().max(1) as f64;
                let w = 0.8 / ng;
                for (g, (label, vals)) in b.groups.iter().enumerate() {
                    let color = PALETTE[g % PALETTE.len()];
                    let rects = vals.iter().enumerate().map(move |(c, v)| {
                        let left = c as f64 - 0.4 + w * g as f64;
                        Rectangle::new([(left, 0.0), (left + w * 0.92, *v)], color.filled())
                    });
                    chart
                        .draw_series(rects)
                        .map_err(e)?
                        .label(label.as_str())
                        .legend(move |(x, y)| {
                            Rectangle::new([(x, y - 5), (x + 16, y + 5)], color.filled())
                        });
                }
            }
            for m in &panel.markers {
                let size = m.size;
                let pts =
                    m.x.iter()
                        .zip(&m.y)
                        .zip(&m.colors)
                        .filter(|((x, y), _)| {
                            x.is_finite()
                                && y.is_finite()
                                && **x >= xa
                                && **x <= xb
                                && **y >= y0
                                && **y <= y1
                        })
                        .map(|((x, y), c)| Circle::new((*x, *y), size, c.filled()));
                chart.draw_series(pts).map_err(e)?;
            }
            for &(a, b) in &panel.bands {
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(a.max(xa), y0), (b.min(xb), y1)],
                        RGBColor(120, 120, 120).mix(0.12).filled(),
                    )))
                    .map_err(e)?;
            }
            for (j, s) in panel.series.iter().enumerate() {
                let color = PALETTE[s.color.unwrap_or(j) % PALETTE.len()];
                let style = color.stroke_width(2);
                let pts =
                    s.x.iter()
                        .zip(&s.y)
                        .filter(|(x, y)| x.is_finite() && y.is_finite())
                        .map(|(x, y)| (*x, *y));
                let anno = if s.dashed {
                    chart
                        .draw_series(DashedLineSeries::new(pts, 8, 5, style))
                        .map_err(e)?
                } else {
                    chart.draw_series(LineSeries::new(pts, style)).map_err(e)?
                };
                if !s.label.is_empty() {
                    anno.label(s.label.as_str()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(3))
                    });
                }
            }
            for (x, y, text) in &panel.notes {
                if *x >= xa && *x <= xb && *y >= y0 && *y <= y1 {
                    chart
                        .draw_series(std::iter::once(Text::new(
                            text.clone(),
                            (*x, *y),
                            (FONT, 15).into_font(),
                        )))
                        .map_err(e)?;
                }
            }
            if panel.series.iter().any(|s| !s.label.is_empty()) || panel.bars.is_some() {
                chart
                    .configure_series_labels()
                    .label_font((FONT, 15))
                    .background_style(WHITE.mix(0.85))
                    .border_style(RGBColor(150, 150, 150))
                    .position(match panel.legend {
                        Corner::UpperLeft => SeriesLabelPosition::UpperLeft,
                        Corner::UpperRight => SeriesLabelPosition::UpperRight,
                        Corner::LowerLeft => SeriesLabelPosition::LowerLeft,
                        Corner::LowerRight => SeriesLabelPosition::LowerRight,
                    })
                    .draw()
                    .map_err(e)?;
            }
        }
        root.present().map_err(e)?;
        Ok(())
    }
}

/// A tick label with as many decimals as the tick spacing `step` needs, and no "-0".
fn tick(v: f64, step: f64) -> String {
    let d = if step > 0.0 && step.is_finite() {
        (-step.log10().floor()).clamp(0.0, 9.0) as usize
    } else {
        2
    };
    let s = format!("{v:.d$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

fn finite_range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if lo > hi { (0.0, 1.0) } else { (lo, hi) }
}

fn pad_range(lo: f64, hi: f64, frac: f64) -> (f64, f64) {
    let span = hi - lo;
    if span <= 1e-12 * (lo.abs() + hi.abs()).max(1e-300) {
        let d = if lo.abs() > 0.0 { 0.1 * lo.abs() } else { 1.0 };
        return (lo - d, hi + d);
    }
    (lo - frac * span, hi + frac * span)
}
