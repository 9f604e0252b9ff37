//! Fisher Vector (thesis eq. 4.5–4.8, 2.33–2.36; Perronnin & Dance 2007, Sánchez et al.
//! 2013) of T descriptors under a diagonal GMM, 2KD values:
//!
//! u_jk = 1/(T√w_k) Σ_t q_tk (x_tj − μ_jk)/σ_jk,
//! v_jk = 1/(T√(2w_k)) Σ_t q_tk [((x_tj − μ_jk)/σ_jk)² − 1],
//! Γ_FV = [u_1ᵀ … u_Kᵀ, v_1ᵀ … v_Kᵀ]ᵀ (all u blocks, then all v blocks; eq. 4.8),
//!
//! then power and L2 normalisation (eq. 4.11–4.12). With weights, 1/T Σ_t becomes
//! Σ_t w_t (·) / Σ_t w_t. The posterior q_tk is `Posterior::Standard` (with w_k and |Σ_k|)
//! by default, or the thesis's eq. 4.5 literally (`Posterior::ThesisLiteral`).
//!
//! Computed from the posterior-weighted moments S0, S1, S2 (GEMMs), in coordinates shifted
//! by the mixture mean Σ_k w_k μ_k:
//! u_jk = (S1_kj − μ_kj S0_k) / (T√w_k σ_jk),
//! v_jk = (S2_kj − 2 μ_kj S1_kj + μ_kj² S0_k − σ²_jk S0_k) / (T√(2w_k) σ²_jk).

use super::{Checked, Encoding, EncodingError, Normalisation, need_gmm};
use crate::dictionary::{DictionaryModel, GmmModel, Posterior};
use faer::MatRef;
use serde::{Deserialize, Serialize};

/// Fisher Vector parameters. Default: standard posterior, PN + L2 (thesis 4.2.2).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct FisherParams {
    pub posterior: Posterior,
    pub normalise: Normalisation,
}

/// The raw (un-normalised) Fisher Vector.
pub fn fisher_vector(
    gmm: &GmmModel,
    x: MatRef<'_, f64>,
    w: &[f64],
    posterior: Posterior,
) -> Vec<f64> {
    let (k, d) = (gmm.means.nrows(), gmm.means.ncols());
    let shift = gmm.mixture_mean();
    let st = gmm.statistics(x, Some(w), &shift, posterior);
    let t = st.mass;
    let mut out = vec![0.0; 2 * k * d];
    for a in 0..k {
        let wk = gmm.weights[a];
        if wk <= 0.0 {
            continue;
        }
        let su = 1.0 / (t * wk.sqrt());
        let sv = 1.0 / (t * (2.0 * wk).sqrt());
        for j in 0..d {
            let m = gmm.means[(a, j)] - shift[j];
            let var = gmm.variances[(a, j)];
            let (s0, s1, s2) = (st.s0[a], st.s1[(a, j)], st.s2[(a, j)]);
            out[a * d + j] = su * (s1 - m * s0) / var.sqrt();
            out[k * d + a * d + j] = sv * ((s2 - 2.0 * m * s1 + m * m * s0) / var - s0);
        }
    }
    out
}

impl Encoding for FisherParams {
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        let g = need_gmm(model, "fisher")?;
        Ok(2 * g.means.nrows() * g.means.ncols())
    }
    fn normalisation(&self) -> Normalisation {
        self.normalise
    }
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError> {
        let g = need_gmm(input.model, "fisher")?;
        Ok(fisher_vector(g, input.x, &input.weights, self.posterior))
    }
}
