//! Published reference numbers the model is held against, shipped with the crate.
//!
//! [`AppendixB`]: the paper's printed S1 matrices (Bonci et al. 2017, Appendix B),
//! transcribed in `data/bonci2017_appendixB.json`.
//! `A1(x1) = c0 + c1 x1`, state order `[phi, delta, y1, psid, phid, deltad, Yr, Yf]`.
//! docs/MODEL.md section 7: B1 and A1 rows 7-8 are reproducible by a correct model; rows 3-6
//! only with the (y1, y1) mass entry set to zero, a derivation slip in the paper.

use crate::state::NX1;
use serde::Deserialize;

/// The JSON text of Appendix B.
pub const APPENDIX_B_JSON: &str = include_str!("../data/bonci2017_appendixB.json");

/// The paper's A1(x1) = c0 + c1 x1 and B1.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct AppendixB {
    /// Constant part of A1.
    #[serde(rename = "A1_c0")]
    pub a1_c0: [[f64; NX1]; NX1],
    /// Part of A1 proportional to x1.
    #[serde(rename = "A1_c1")]
    pub a1_c1: [[f64; NX1]; NX1],
    /// B1, the column of tau.
    #[serde(rename = "B1")]
    pub b1: [f64; NX1],
}

impl AppendixB {
    /// The shipped transcription.
    pub fn paper() -> Self {
        serde_json::from_str(APPENDIX_B_JSON)
            .expect("the shipped Appendix B transcription parses (tested)")
    }

    /// The paper's A1 entry (i, j) at speed `x1` (m/s).
    pub fn a1(&self, i: usize, j: usize, x1: f64) -> f64 {
        self.a1_c0[i][j] + self.a1_c1[i][j] * x1
    }
}
