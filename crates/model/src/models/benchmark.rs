//! The linearized benchmark bicycle of Meijaard, Papadopoulos, Ruina and Schwab
//! (2007), "Linearized dynamics equations for the balance and steer of a bicycle: a
//! benchmark and review", Proc. R. Soc. A 463, 1955-1982, section 5:
//!
//! `M qdd + v C1 qd + (g K0 + v^2 K2) q = f`, `q = [phi, delta]` (roll, steer).
//!
//! As a [`Model`] with states `[phi, delta, phid, deltad]`, inputs `[T_phi, T_delta]`
//! (roll and steer torques) and the forward speed `v` fixed per instance, so the whole
//! linear-analysis pipeline can be checked against the field's standard reference
//! (its Table 2 eigenvalues, weave speed 4.29238253634111 m/s, capsize speed
//! 6.02426201538837 m/s). The matrices are shipped in `data/benchmark_bicycle.json`.
//!
//! Note the benchmark's axes: roll and steer are positive to the right as in SAE, and
//! the benchmark bicycle's modes are weave, capsize and castering.

use super::Model;
use crate::Scalar;
use crate::error::{ModelError, Result};
use nalgebra::{Matrix2, SVector};
use serde::Deserialize;

/// The JSON text of the benchmark matrices.
pub const BENCHMARK_JSON: &str = include_str!("../../data/benchmark_bicycle.json");

/// State names of the benchmark bicycle.
pub const BENCHMARK_STATE_NAMES: [&str; 4] = ["phi", "delta", "phid", "deltad"];
/// State units.
pub const BENCHMARK_STATE_UNITS: [&str; 4] = ["rad", "rad", "rad/s", "rad/s"];
/// Input names.
pub const BENCHMARK_INPUT_NAMES: [&str; 2] = ["T_phi", "T_delta"];
/// Input units.
pub const BENCHMARK_INPUT_UNITS: [&str; 2] = ["N m", "N m"];

/// The published matrices.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct BenchmarkMatrices {
    /// Gravity (m/s^2).
    pub g: f64,
    /// Mass matrix.
    #[serde(rename = "M")]
    pub m: [[f64; 2]; 2],
    /// Velocity-proportional damping-like matrix.
    #[serde(rename = "C1")]
    pub c1: [[f64; 2]; 2],
    /// Gravity stiffness.
    #[serde(rename = "K0")]
    pub k0: [[f64; 2]; 2],
    /// Velocity-squared stiffness.
    #[serde(rename = "K2")]
    pub k2: [[f64; 2]; 2],
}

impl BenchmarkMatrices {
    /// The published benchmark.
    pub fn published() -> Self {
        #[derive(Deserialize)]
        struct File {
            g: f64,
            #[serde(rename = "M")]
            m: [[f64; 2]; 2],
            #[serde(rename = "C1")]
            c1: [[f64; 2]; 2],
            #[serde(rename = "K0")]
            k0: [[f64; 2]; 2],
            #[serde(rename = "K2")]
            k2: [[f64; 2]; 2],
        }
        let f: File = serde_json::from_str(BENCHMARK_JSON)
            .expect("the shipped benchmark matrices parse (tested)");
        Self {
            g: f.g,
            m: f.m,
            c1: f.c1,
            k0: f.k0,
            k2: f.k2,
        }
    }
}

fn mat(a: &[[f64; 2]; 2]) -> Matrix2<f64> {
    Matrix2::new(a[0][0], a[0][1], a[1][0], a[1][1])
}

/// The benchmark bicycle at forward speed `v`.
#[derive(Debug, Clone, PartialEq)]
pub struct Benchmark {
    /// Forward speed (m/s).
    pub v: f64,
    minv: Matrix2<f64>,
    /// `M^-1 v C1`.
    damp: Matrix2<f64>,
    /// `M^-1 (g K0 + v^2 K2)`.
    stiff: Matrix2<f64>,
    matrices: BenchmarkMatrices,
}

impl Benchmark {
    /// The published benchmark at speed `v` (m/s).
    ///
    /// # Errors
    /// A non-finite speed.
    pub fn new(v: f64) -> Result<Self> {
        Self::with_matrices(BenchmarkMatrices::published(), v)
    }

    /// Any matrices of the benchmark form at speed `v`.
    ///
    /// # Errors
    /// A non-finite speed; a singular mass matrix.
    pub fn with_matrices(matrices: BenchmarkMatrices, v: f64) -> Result<Self> {
        if !v.is_finite() {
            return Err(ModelError::InvalidSetting {
                field: "benchmark speed v",
                value: v,
                rule: "must be finite (m/s)",
            });
        }
        let minv = mat(&matrices.m).try_inverse().ok_or(ModelError::Singular {
            what: "benchmark mass matrix M",
        })?;
        let damp = minv * mat(&matrices.c1) * v;
        let stiff = minv * (mat(&matrices.k0) * matrices.g + mat(&matrices.k2) * (v * v));
        Ok(Self {
            v,
            minv,
            damp,
            stiff,
            matrices,
        })
    }

    /// The matrices.
    pub fn matrices(&self) -> &BenchmarkMatrices {
        &self.matrices
    }
}

impl Model<4, 2> for Benchmark {
    fn name(&self) -> &'static str {
        "benchmark"
    }
    fn state_names(&self) -> &'static [&'static str; 4] {
        &BENCHMARK_STATE_NAMES
    }
    fn state_units(&self) -> &'static [&'static str; 4] {
        &BENCHMARK_STATE_UNITS
    }
    fn input_names(&self) -> &'static [&'static str; 2] {
        &BENCHMARK_INPUT_NAMES
    }
    fn input_units(&self) -> &'static [&'static str; 2] {
        &BENCHMARK_INPUT_UNITS
    }
    fn rhs<T: Scalar>(&self, x: &SVector<T, 4>, u: &SVector<T, 2>) -> SVector<T, 4> {
        let row = |i: usize| {
            u[0] * self.minv[(i, 0)] + u[1] * self.minv[(i, 1)]
                - x[2] * self.damp[(i, 0)]
                - x[3] * self.damp[(i, 1)]
                - x[0] * self.stiff[(i, 0)]
                - x[1] * self.stiff[(i, 1)]
        };
        SVector::<T, 4>::from([x[2], x[3], row(0), row(1)])
    }
}
