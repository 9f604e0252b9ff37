//! Kernel-codebook Bag of Features (thesis eq. 2.25–2.26; Ovsjanikov et al. 2009,
//! Bronstein et al. 2011): each descriptor x_i gets the soft assignment
//! θ_k(x_i) = c(x_i) exp(−‖x_i − p_k‖² / 2σ²) with c making ‖θ(x_i)‖₁ = 1 (computed by
//! log-sum-exp, so far descriptors do not underflow to 0/0), and the shape's BoF is the
//! area integral Γ = Σ_i θ(x_i) a_i (a_i the weights; 1/T each with `weights = None`).

use super::{Encoding, EncodingError, Normalisation, check_input, codebook, invalid, pool_chunks};
use crate::dictionary::DictionaryModel;
use faer::MatRef;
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
    pub fn validate(&self) -> Result<(), EncodingError> {
        if let Some(s) = self.sigma
            && !(s.is_finite() && s > 0.0)
        {
            return Err(invalid("sigma", format!("must be finite and > 0, got {s}")));
        }
        Ok(())
    }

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
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        Ok(model.size())
    }
    fn encode(
        &self,
        model: &DictionaryModel,
        x: MatRef<'_, f64>,
        weights: Option<&[f64]>,
    ) -> Result<Vec<f64>, EncodingError> {
        self.validate()?;
        let (w, _) = check_input(model, x, weights)?;
        let sigma = self.sigma_for(model);
        let cb = codebook(model);
        let k = cb.centres.nrows();
        let inv = 1.0 / (2.0 * sigma * sigma);
        let per_chunk = |s: usize, d: MatRef<'_, f64>| {
            let mut h = vec![0.0; k];
            let mut t = vec![0.0; k];
            for i in 0..d.ncols() {
                let col = d.col(i);
                let mn = (0..k).map(|a| col[a]).fold(f64::INFINITY, f64::min);
                let mut sum = 0.0;
                for a in 0..k {
                    t[a] = (-(col[a] - mn) * inv).exp();
                    sum += t[a];
                }
                for a in 0..k {
                    h[a] += w[s + i] * t[a] / sum;
                }
            }
            h
        };
        let mut h = pool_chunks(cb.centres.as_ref(), x, per_chunk, |a, b| a + b);
        self.normalise.apply(&mut h);
        Ok(h)
    }
}
