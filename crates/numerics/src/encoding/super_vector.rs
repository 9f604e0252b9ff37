//! Super Vector (thesis eq. 4.9–4.10, 2.37–2.40; Zhou et al. 2010), K(D+1) values:
//!
//! p_k = (1/T) Σ_t q_tk,  s_k = s √p_k,
//! u_k = 1/(T √p_k) Σ_t q_tk (x_t − μ_k)                 (`SvScaling::Mean`, default),
//! Γ_SV = [s_1, u_1ᵀ, …, s_K, u_Kᵀ]ᵀ, then PN + L2 (eq. 4.11–4.12).
//!
//! Zhou et al. 2010 pool (1/T) Σ_t (1/√p_k) [s q_tk, q_tk (x_t − μ_k)], which gives
//! s_k = s√p_k and the 1/T in u_k. The thesis's eq. 4.9 prints u_k without the 1/T
//! (`SvScaling::ThesisSum`): then u_k grows with the number of vertices while s_k does
//! not, so after L2 normalisation the mass terms' share depends on mesh size. We default
//! to Zhou et al.'s form and keep the literal one as an option. With weights, (1/T) Σ_t
//! becomes Σ_t w_t (·) / Σ_t w_t (and `ThesisSum` multiplies u_k by T). Components with
//! p_k = 0 contribute zeros. q_tk: GMM posterior as in `FisherParams`.

use super::{Checked, Encoding, EncodingError, Normalisation, invalid, need_gmm};
use crate::dictionary::{DictionaryModel, GmmModel, Posterior};
use faer::MatRef;
use serde::{Deserialize, Serialize};

/// How u_k is scaled.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum SvScaling {
    /// Zhou et al. 2010: u_k = 1/(T√p_k) Σ q_tk (x_t − μ_k). Default.
    #[default]
    Mean,
    /// The thesis's eq. 4.9 as printed: u_k = 1/√p_k Σ q_tk (x_t − μ_k).
    ThesisSum,
}

/// Super Vector parameters. `s = 1` is not from the thesis (which leaves s as "a weight
/// to balance s_k and u_k numerically"; Zhou et al. 2010 tune it per task).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuperVectorParams {
    /// The weight s of s_k = s√p_k.
    pub s: f64,
    pub scaling: SvScaling,
    pub posterior: Posterior,
    pub normalise: Normalisation,
}

impl Default for SuperVectorParams {
    fn default() -> Self {
        SuperVectorParams {
            s: 1.0,
            scaling: SvScaling::Mean,
            posterior: Posterior::Standard,
            normalise: Normalisation::default(),
        }
    }
}

/// The raw (un-normalised) Super Vector. `count` is T (for `ThesisSum`).
pub fn super_vector(
    gmm: &GmmModel,
    x: MatRef<'_, f64>,
    w: &[f64],
    params: &SuperVectorParams,
) -> Vec<f64> {
    let (k, d) = (gmm.means.nrows(), gmm.means.ncols());
    let shift = gmm.mixture_mean();
    let st = gmm.statistics(x, Some(w), &shift, params.posterior);
    let t = st.mass;
    let extra = match params.scaling {
        SvScaling::Mean => 1.0,
        SvScaling::ThesisSum => x.nrows() as f64,
    };
    let mut out = vec![0.0; k * (d + 1)];
    for a in 0..k {
        let p = st.s0[a] / t;
        if p <= 0.0 {
            continue;
        }
        let base = a * (d + 1);
        out[base] = params.s * p.sqrt();
        let scale = extra / (t * p.sqrt());
        for j in 0..d {
            let m = gmm.means[(a, j)] - shift[j];
            out[base + 1 + j] = scale * (st.s1[(a, j)] - m * st.s0[a]);
        }
    }
    out
}

impl Encoding for SuperVectorParams {
    fn validate(&self) -> Result<(), EncodingError> {
        if !(self.s.is_finite() && self.s >= 0.0) {
            return Err(invalid(
                "s",
                format!("must be finite and >= 0, got {}", self.s),
            ));
        }
        Ok(())
    }
    fn output_len(&self, model: &DictionaryModel) -> Result<usize, EncodingError> {
        let g = need_gmm(model, "super-vector")?;
        Ok(g.means.nrows() * (g.means.ncols() + 1))
    }
    fn normalisation(&self) -> Normalisation {
        self.normalise
    }
    fn code(&self, input: &Checked<'_>) -> Result<Vec<f64>, EncodingError> {
        let g = need_gmm(input.model, "super-vector")?;
        Ok(super_vector(g, input.x, &input.weights, self))
    }
}
