//! Kernel-codebook Bag of Features (thesis eq. 2.25–2.26; Ovsjanikov et al. 2009,
//! Bronstein et al. 2011): each descriptor x_i gets the soft assignment
//! θ_k(x_i) = c(x_i) exp(−‖x_i − p_k‖² / 2σ²) with c making ‖θ(x_i)‖₁ = 1 (computed by
//! log-sum-exp, so far descriptors do not underflow to 0/0), and the shape's BoF is the
//! area integral Γ = Σ_i θ(x_i) a_i (a_i the weights; 1/T each with `weights = None`).

use super::{Checked, Encoding, EncodingError, Normalisation, codebook, invalid, pool_rows};
use crate::dictionary::DictionaryModel;
use faer::ColRef;
use serde::{Deserialize, Serialize};

/// BoF parameters. `sigma = None` (default) takes σ = 2 × the median codeword radius (RMS
/// distance of a cluster's training points to its centre), the rule of Bronstein et al.
/// 2011 ("twice the median size of the clusters"); not from the thesis.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BofParams {
    /// Kernel width σ of eq. 2.25; `None` = 2 × median cluster radius.
    pub sigma: Option<f64>,
    pub normalise: Normalisation,
}

impl Default for BofParams {
    fn default() -> Self {
        BofParams {
            sigma: None,
            normalise: Normalisation::NONE,
        }
    }
}

impl BofParams {
    /// The σ used with `model`.
    pub fn sigma_for(&self, model: &DictionaryModel) -> f64 {
        if let Some(s) = self.sigma {
            return s;
        }
        let mut r = codebook(model).radii;
        r.sort_by(f64::total_cmp);
        let med = if r.is_empty() {
            0.0
        } else if r.len() % 2 == 1 {
            r[r.len() / 2]
        } else {
            0.5 * (r[r.len() / 2 - 1] + r[r.len() / 2])
        };
        if med > 0.0 { 2.0 * med } else { 1.0 }
    }
}

impl Encoding for BofParams {
    fn validate(&self) -> Result<(), EncodingError> {
        if let Some(s) = self.sigma
            && !(s.is_finite() && s > 0.0)
        {
            return Err(invalid("sigma", format!("must be finite and > 0, got {s}")));
        }
        Ok(())
    }
    fn normalisation(&self) -> Normalisation {
        self.normalise
    }
    /// Each row's weight spread over the codewords by the normalised kernel θ(x_i).
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError> {
        let sigma = self.sigma_for(input.model);
        let inv = 1.0 / (2.0 * sigma * sigma);
        let w = &input.weights;
        let soft = |h: &mut [f64], row: usize, d: ColRef<'_, f64>| {
            let mn = d.iter().copied().fold(f64::INFINITY, f64::min);
            let t: Vec<f64> = d.iter().map(|v| (-(v - mn) * inv).exp()).collect();
            let total: f64 = t.iter().sum();
            for (h, t) in h.iter_mut().zip(&t) {
                *h += w[row] * t / total;
            }
        };
        let sum = |a: f64, b: f64| a + b;
        Ok(pool_rows(&codebook(input.model), input.x, sum, soft))
    }
}
