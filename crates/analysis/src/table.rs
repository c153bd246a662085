//! Column tables and CSV output.

use crate::error::{AnalysisError, Result, ensure_parent};
use motodyn_model::Model;
use motodyn_model::simulate::Trajectory;
use motodyn_model::state::{POSE_NAMES, POSE_UNITS};
use std::path::Path;

/// One column: name, unit, values.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// Name.
    pub name: String,
    /// Unit ("-" for dimensionless).
    pub unit: String,
    /// Values.
    pub values: Vec<f64>,
}

/// Columns of equal length.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Table {
    /// The columns, in order.
    pub columns: Vec<Column>,
}

/// The unit of a derived signal of S, S3, S2 (`motodyn_model::models::SIGNAL_NAMES`).
pub fn signal_unit(name: &str) -> &'static str {
    if name.starts_with("lambda") || name.starts_with("sigma") || name.starts_with("util") {
        "-"
    } else if name.starts_with("x_contact") {
        "m/s"
    } else {
        "rad"
    }
}

impl Table {
    /// Add a column.
    pub fn push(&mut self, name: impl Into<String>, unit: impl Into<String>, values: Vec<f64>) {
        self.columns.push(Column {
            name: name.into(),
            unit: unit.into(),
            values,
        });
    }

    /// The column named `name`.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.columns
            .iter()
            .find(|c| c.name == name)
            .map(|c| c.values.as_slice())
    }

    /// Number of rows (of the first column).
    pub fn rows(&self) -> usize {
        self.columns.first().map_or(0, |c| c.values.len())
    }

    /// The table of a trajectory: time, states, pose (if any), inputs, the model's
    /// derived signals.
    pub fn from_trajectory<M: Model<NX, NU>, const NX: usize, const NU: usize>(
        model: &M,
        tr: &Trajectory<NX, NU>,
    ) -> Self {
        let mut t = Table::default();
        t.push("t", "s", tr.t.clone());
        for (i, (n, u)) in model
            .state_names()
            .iter()
            .zip(model.state_units())
            .enumerate()
        {
            t.push(*n, *u, tr.x.iter().map(|x| x[i]).collect());
        }
        if !tr.pose.is_empty() {
            for i in 0..3 {
                t.push(
                    POSE_NAMES[i],
                    POSE_UNITS[i],
                    tr.pose.iter().map(|p| p[i]).collect(),
                );
            }
        }
        for (i, (n, u)) in model
            .input_names()
            .iter()
            .zip(model.input_units())
            .enumerate()
        {
            t.push(*n, *u, tr.u.iter().map(|v| v[i]).collect());
        }
        let sig: Vec<Vec<f64>> =
            tr.x.iter()
                .zip(&tr.u)
                .map(|(x, u)| model.signals(x, u))
                .collect();
        for (j, n) in model.signal_names().iter().enumerate() {
            t.push(*n, signal_unit(n), sig.iter().map(|s| s[j]).collect());
        }
        for (j, n) in tr.internal_names.iter().enumerate() {
            t.push(n.clone(), "-", tr.internal.iter().map(|z| z[j]).collect());
        }
        t
    }

    /// Write as CSV with a `name [unit]` header.
    ///
    /// # Errors
    /// Columns of different lengths; the file cannot be written.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let n = self.rows();
        if let Some(c) = self.columns.iter().find(|c| c.values.len() != n) {
            return Err(AnalysisError::Data {
                what: path.display().to_string(),
                message: format!(
                    "column `{}` has {} rows, expected {n}",
                    c.name,
                    c.values.len()
                ),
            });
        }
        ensure_parent(path)?;
        let err = |e: csv::Error| AnalysisError::Csv {
            path: path.display().to_string(),
            message: e.to_string(),
        };
        let mut w = csv::Writer::from_path(path).map_err(err)?;
        w.write_record(
            self.columns
                .iter()
                .map(|c| format!("{} [{}]", c.name, c.unit)),
        )
        .map_err(err)?;
        for k in 0..n {
            w.write_record(self.columns.iter().map(|c| c.values[k].to_string()))
                .map_err(err)?;
        }
        w.flush().map_err(|source| AnalysisError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Ok(())
    }
}
