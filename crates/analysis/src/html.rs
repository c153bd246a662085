//! One self-contained HTML page per study: CSS inline, figures as inline SVG,
//! no script and no network, written atomically (a temporary file renamed), so
//! that a reader never meets a half-written page.
//!
//! ```
//! use motodyn_analysis::html::Page;
//! let mut p = Page::new("A study");
//! p.heading("Results");
//! p.table(&["controller", "brake ratio"], &[vec!["mpc".into(), "0.397".into()]]);
//! let html = p.render();
//! assert!(html.starts_with("<!DOCTYPE html>") && html.contains("<td class=\"num\">0.397</td>"));
//! ```

use crate::error::{AnalysisError, Result};
use std::fmt::Write as _;
use std::path::Path;

/// Text made safe for HTML element content and attribute values.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            _ => out.push(c),
        }
    }
    out
}

const STYLE: &str = "body{font-family:'DejaVu Sans',Verdana,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em;color:#222;line-height:1.4}\
h1{font-size:1.6em}h2{font-size:1.25em;margin-top:1.8em;border-bottom:1px solid #ccc}\
table{border-collapse:collapse;margin:1em 0;font-size:0.9em}th,td{border:1px solid #bbb;padding:0.25em 0.6em}\
th{background:#eee}td.num{text-align:right;font-variant-numeric:tabular-nums}\
figure{margin:1.5em 0}figure svg{max-width:100%;height:auto}figcaption{font-size:0.9em;color:#444}\
pre{background:#f6f6f6;padding:0.6em;overflow-x:auto;font-size:0.85em}details{margin:0.5em 0}\
.row{display:flex;flex-wrap:wrap;gap:1em}.row figure{flex:0 1 31%;min-width:300px;margin:0.5em 0}\
.wide{overflow-x:auto}p.missing{color:#a00;border-left:4px solid #a00;padding-left:0.6em}";

/// A page being built: blocks in reading order.
#[derive(Debug, Clone, Default)]
pub struct Page {
    title: String,
    body: String,
    figures: usize,
}

impl Page {
    /// An empty page with this title (also its first heading).
    pub fn new(title: &str) -> Self {
        Self {
            title: title.to_string(),
            body: String::new(),
            figures: 0,
        }
    }

    /// A section heading.
    pub fn heading(&mut self, text: &str) {
        let _ = writeln!(self.body, "<h2>{}</h2>", escape(text));
    }

    /// A paragraph of text.
    pub fn paragraph(&mut self, text: &str) {
        let _ = writeln!(self.body, "<p>{}</p>", escape(text));
    }

    /// A line of preformatted text (a command to run).
    pub fn code(&mut self, text: &str) {
        let _ = writeln!(self.body, "<pre>{}</pre>", escape(text));
    }

    /// A table; cells that read as numbers are right-aligned.
    pub fn table(&mut self, header: &[&str], rows: &[Vec<String>]) {
        self.table_markup(header, rows);
    }

    /// A table collapsed under `summary` (a long one, read on demand).
    pub fn details_table(&mut self, summary: &str, header: &[&str], rows: &[Vec<String>]) {
        let _ = writeln!(self.body, "<details><summary>{}</summary>", escape(summary));
        self.table_markup(header, rows);
        self.body.push_str("</details>\n");
    }

    /// Figures side by side (wrapping on a narrow screen) until [`Page::end_row`].
    pub fn begin_row(&mut self) {
        self.body.push_str("<div class=\"row\">\n");
    }

    /// The end of [`Page::begin_row`]'s figures.
    pub fn end_row(&mut self) {
        self.body.push_str("</div>\n");
    }

    /// Where a figure should be and is not: its file and why.
    pub fn missing(&mut self, file: &str, why: &str) {
        let _ = writeln!(
            self.body,
            "<p class=\"missing\">Figure missing: {} ({})</p>",
            escape(file),
            escape(why)
        );
    }

    fn table_markup(&mut self, header: &[&str], rows: &[Vec<String>]) {
        self.body
            .push_str("<div class=\"wide\"><table>\n<thead><tr>");
        for h in header {
            let _ = write!(self.body, "<th>{}</th>", escape(h));
        }
        self.body.push_str("</tr></thead>\n<tbody>\n");
        for row in rows {
            self.body.push_str("<tr>");
            for cell in row {
                let numeric = cell.trim().parse::<f64>().is_ok();
                let class = if numeric { " class=\"num\"" } else { "" };
                let _ = write!(self.body, "<td{class}>{}</td>", escape(cell));
            }
            self.body.push_str("</tr>\n");
        }
        self.body.push_str("</tbody>\n</table></div>\n");
    }

    /// A figure from an SVG document (its XML declaration and doctype
    /// dropped), with a caption.
    ///
    /// # Errors
    /// The markup has no `<svg` element.
    pub fn figure(&mut self, svg: &str, caption: &str) -> Result<()> {
        let start = svg.find("<svg").ok_or_else(|| AnalysisError::Data {
            what: "an HTML figure".into(),
            message: "the markup has no <svg> element".into(),
        })?;
        self.figures += 1;
        let _ = writeln!(
            self.body,
            "<figure id=\"figure-{}\">\n{}\n<figcaption>Figure {}. {}</figcaption>\n</figure>",
            self.figures,
            svg[start..].trim_end(),
            self.figures,
            escape(caption)
        );
        Ok(())
    }

    /// A figure from an SVG file already written (the study's own plots).
    ///
    /// # Errors
    /// The file cannot be read or holds no `<svg` element.
    pub fn figure_file(&mut self, svg: &Path, caption: &str) -> Result<()> {
        let text = std::fs::read_to_string(svg).map_err(|source| AnalysisError::Io {
            path: svg.display().to_string(),
            source,
        })?;
        self.figure(&text, caption)
    }

    /// A collapsed block of preformatted text (an input file, a log).
    pub fn details(&mut self, summary: &str, text: &str) {
        let _ = writeln!(
            self.body,
            "<details><summary>{}</summary>\n<pre>{}</pre>\n</details>",
            escape(summary),
            escape(text)
        );
    }

    /// How many figures the page has.
    pub fn figures(&self) -> usize {
        self.figures
    }

    /// The whole page.
    pub fn render(&self) -> String {
        format!(
            "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>{t}</title>\n<style>{STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n{}</body>\n</html>\n",
            self.body,
            t = escape(&self.title)
        )
    }

    /// Write the page to `path` through a temporary file beside it, renamed
    /// into place: never a half-written page.
    ///
    /// # Errors
    /// The file cannot be written or renamed.
    pub fn write(&self, path: &Path) -> Result<()> {
        let tmp = path.with_extension("html.tmp");
        let io = |p: &Path| {
            let p = p.display().to_string();
            move |e: std::io::Error| AnalysisError::Io { path: p, source: e }
        };
        if let Err(e) = std::fs::write(&tmp, self.render()) {
            std::fs::remove_file(&tmp).ok();
            return Err(io(&tmp)(e));
        }
        std::fs::rename(&tmp, path).map_err(|e| {
            std::fs::remove_file(&tmp).ok();
            io(path)(e)
        })
    }
}

/// The UTC date and time of `secs` since the Unix epoch, as
/// `YYYY-MM-DD HH:MM:SS UTC` (the civil calendar from days, H. Hinnant's
/// algorithm).
pub fn utc(secs: u64) -> String {
    let days = (secs / 86_400) as i64;
    let rem = secs % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02} {:02}:{:02}:{:02} UTC",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_and_numbers_align_right() {
        let mut p = Page::new("a < b & c");
        p.table(&["x"], &[vec!["<script>".into()], vec!["1.5e-3".into()]]);
        p.details("file \"x\"", "a = 1 # <b>");
        let h = p.render();
        assert!(h.contains("<title>a &lt; b &amp; c</title>"));
        assert!(h.contains("<td>&lt;script&gt;</td>"));
        assert!(h.contains("<td class=\"num\">1.5e-3</td>"));
        assert!(h.contains("<summary>file &quot;x&quot;</summary>"));
        assert!(!h.contains("<script>"));
    }

    #[test]
    fn a_figure_needs_svg_and_drops_the_xml_declaration() {
        let mut p = Page::new("t");
        assert!(p.figure("<png/>", "no").is_err());
        p.figure("<?xml version=\"1.0\"?>\n<svg width=\"1\"></svg>", "one")
            .unwrap();
        let h = p.render();
        assert!(!h.contains("<?xml"));
        assert!(h.contains("<svg width=\"1\"></svg>") && h.contains("Figure 1. one"));
        assert_eq!(p.figures(), 1);
    }

    #[test]
    fn dates_are_the_civil_calendar() {
        assert_eq!(utc(0), "1970-01-01 00:00:00 UTC");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00 UTC");
        assert_eq!(utc(1_797_552_000 + 3661), "2026-12-18 01:01:01 UTC");
    }
}
