//! Figures 4.3/4.4, 5.2/5.3 and 7.8/7.9 for one shape: its descriptors (HKS, SI-HKS, WKS,
//! IWKS) computed from one spectrum as the pipeline's descriptor stage computes them,
//! each analysed by [`gmm_residuals`]; the thesis's figures and plateaus per operator;
//! and how each signature's mean residual levels off ([`Plateau`]).

use super::{FigureError, GmmResidualParams, GmmResidualResult, gmm_residuals};
use crate::descriptor::{DescriptorName, DescriptorParams, LogNormParams, ShiftParams};
use crate::operator::OperatorKind;
use crate::spectrum::Spectrum;

/// The signatures of Figure 4.3's rows, in its order.
pub const FIGURE_DESCRIPTORS: [DescriptorName; 4] = [
    DescriptorName::Hks,
    DescriptorName::Sihks,
    DescriptorName::Wks,
    DescriptorName::Iwks,
];

/// The offset of a signature's seed (HKS 0, SI-HKS 1, WKS 2, IWKS 3: its row of Figure
/// 4.3), so each draws the same columns whether run alone or with the others.
pub fn seed_offset(d: DescriptorName) -> u64 {
    match d {
        DescriptorName::Sihks => 1,
        DescriptorName::Wks => 2,
        DescriptorName::Iwks => 3,
        DescriptorName::Hks | DescriptorName::Shapedna | DescriptorName::Gps => 0,
    }
}

/// How the descriptors of [`signature_residuals`] are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SignatureOptions {
    /// The pipeline's curvature shift (m = 0.3, eq. 4.1).
    pub shift: bool,
    /// The pipeline's log normalisation of point-cloud descriptors (thesis 7.3; the
    /// SI-HKS is left out by `DescriptorParams::compute`).
    pub log_normalize: bool,
}

/// The descriptor parameters of one signature under `options` (the descriptor's own
/// defaults otherwise).
pub fn signature_params(d: DescriptorName, options: SignatureOptions) -> DescriptorParams {
    let mut p = DescriptorParams::new(d.with_defaults());
    if !options.shift {
        p.shift = ShiftParams::disabled();
    }
    if options.log_normalize {
        p.log_normalization = LogNormParams::thesis_mflo();
    }
    p
}

/// Each of `descriptors` of one shape (its spectrum, per-vertex k₁ and mass), then
/// [`gmm_residuals`] on it with the seed `params.seed + seed_offset`. `done` is called
/// after each signature (progress).
pub fn signature_residuals(
    spectrum: &Spectrum,
    k1: &[f64],
    mass: &[f64],
    descriptors: &[DescriptorName],
    options: SignatureOptions,
    params: &GmmResidualParams,
    mut done: impl FnMut(DescriptorName),
) -> Result<Vec<(DescriptorName, GmmResidualResult)>, FigureError> {
    let mut results = Vec::with_capacity(descriptors.len());
    for &d in descriptors {
        let m = signature_params(d, options)
            .compute(spectrum, Some(k1), mass)
            .map_err(|source| FigureError::Descriptor {
                descriptor: d.name(),
                source,
            })?;
        let p = GmmResidualParams {
            seed: params.seed.wrapping_add(seed_offset(d)),
            ..params.clone()
        };
        let r = gmm_residuals(m.as_ref(), &p).map_err(|e| FigureError::Signature {
            descriptor: d.name(),
            source: Box::new(e),
        })?;
        results.push((d, r));
        done(d);
    }
    Ok(results)
}

/// What the thesis shows of an operator's GMM residuals.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ThesisGmmFigures {
    /// The histogram figure and the residual figure, e.g. ("4.3", "4.4").
    pub histograms: &'static str,
    pub residuals: &'static str,
    /// The thesis's claim about the residuals.
    pub claim: &'static str,
}

/// The thesis's GMM-residual figures of an operator, if it has them (LBO, KLBO, MFLO).
pub fn thesis_gmm_figures(o: OperatorKind) -> Option<ThesisGmmFigures> {
    let (histograms, residuals, claim) = match o {
        OperatorKind::Lbo => (
            "4.3",
            "4.4",
            "Thesis (Figure 4.4, section 4.4.1): the error decreases with the number of \
             components and stabilises at ≈ 0.002 from about 5 components.",
        ),
        OperatorKind::Klbo => (
            "5.2",
            "5.3",
            "Thesis (Figure 5.3, section 5.2): the errors stabilise around 0.002 for all \
             signatures (HKS, SI-HKS, WKS, IWKS), in most cases from about 5 components.",
        ),
        OperatorKind::Mflo => (
            "7.8",
            "7.9",
            "Thesis (Figure 7.9, section 7.4.2): the errors stabilise around 0.006 for \
             SI-HKS, WKS and IWKS and around 0.008 for the HKS, from about 5 components.",
        ),
        _ => return None,
    };
    Some(ThesisGmmFigures {
        histograms,
        residuals,
        claim,
    })
}

/// The thesis's plateau of R for an operator and a signature (Figures 4.4, 5.3: ≈ 0.002
/// for every signature; Figure 7.9: ≈ 0.006 for SI-HKS, WKS, IWKS and ≈ 0.008 for HKS).
pub fn thesis_plateau(o: OperatorKind, d: DescriptorName) -> Option<f64> {
    match o {
        OperatorKind::Lbo | OperatorKind::Klbo => Some(0.002),
        OperatorKind::Mflo if d == DescriptorName::Hks => Some(0.008),
        OperatorKind::Mflo => Some(0.006),
        _ => None,
    }
}

/// The component count from which R is read as levelled off ("from about 5 components").
pub const PLATEAU_FROM: usize = 5;

/// How one signature's mean R levels off. "Stable" reads the thesis's "stabilises" as:
/// mean R at K ≥ [`PLATEAU_FROM`] never exceeds 1.5 × its minimum over those K; "≈ x"
/// as within a factor 2 (x/2–2x).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Plateau {
    /// Mean R at the first component count.
    pub first: f64,
    /// Mean R at K = 5, if 5 is one of the counts.
    pub at_plateau_start: Option<f64>,
    /// The smallest mean R and its component count.
    pub min: f64,
    pub min_components: usize,
    /// Whether R is stable over K ≥ 5 (`None`: no such K).
    pub stable: Option<bool>,
    /// Against a plateau value x: whether every mean R, and every mean R/v, at K ≥ 5 is
    /// within x/2..2x (`None`: no plateau given, or no K ≥ 5).
    pub near: Option<(bool, bool)>,
}

impl Plateau {
    /// The plateau of `r`'s mean residuals, compared with `plateau` if given.
    pub fn of(r: &GmmResidualResult, plateau: Option<f64>) -> Plateau {
        let (imin, min) =
            r.mean_residual
                .iter()
                .copied()
                .enumerate()
                .fold(
                    (0, f64::INFINITY),
                    |acc, (i, x)| if x < acc.1 { (i, x) } else { acc },
                );
        let tail: Vec<(f64, f64)> = r
            .components
            .iter()
            .zip(r.mean_residual.iter().zip(&r.mean_residual_prob))
            .filter(|(c, _)| **c >= PLATEAU_FROM)
            .map(|(_, (a, b))| (*a, *b))
            .collect();
        let stable = (!tail.is_empty()).then(|| {
            let tmin = tail.iter().map(|t| t.0).fold(f64::INFINITY, f64::min);
            let tmax = tail.iter().map(|t| t.0).fold(0.0, f64::max);
            tmax <= 1.5 * tmin
        });
        let near = plateau.filter(|_| !tail.is_empty()).map(|x| {
            let near = |v: f64| (x / 2.0..=x * 2.0).contains(&v);
            (
                tail.iter().all(|t| near(t.0)),
                tail.iter().all(|t| near(t.1)),
            )
        });
        Plateau {
            first: r.mean_residual.first().copied().unwrap_or(f64::NAN),
            at_plateau_start: r
                .components
                .iter()
                .position(|&c| c == PLATEAU_FROM)
                .map(|i| r.mean_residual[i]),
            min,
            min_components: r.components.get(imin).copied().unwrap_or(0),
            stable,
            near,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn result(components: Vec<usize>, mean: Vec<f64>, prob: Vec<f64>) -> GmmResidualResult {
        GmmResidualResult {
            vertices: 100,
            features: vec![0],
            components,
            histograms: Vec::new(),
            fits: Vec::new(),
            mean_residual: mean,
            mean_residual_prob: prob,
        }
    }

    #[test]
    fn plateau_by_hand() {
        // K = 1..7; from K = 5: 0.003, 0.0025, 0.004, and 0.004 > 1.5 × 0.0025: not stable.
        let r = result(
            (1..=7).collect(),
            vec![0.1, 0.05, 0.01, 0.004, 0.003, 0.0025, 0.004],
            vec![0.002; 7],
        );
        let p = Plateau::of(&r, Some(0.002));
        assert_eq!(p.first, 0.1);
        assert_eq!(p.at_plateau_start, Some(0.003));
        assert_eq!((p.min, p.min_components), (0.0025, 6));
        assert_eq!(p.stable, Some(false));
        // R within 0.001..0.004 at K ≥ 5: yes (0.004 is the edge); R/v = 0.002: yes.
        assert_eq!(p.near, Some((true, true)));
        let p = Plateau::of(&r, Some(0.0012));
        assert_eq!(p.near, Some((false, true)));
        let flat = result(vec![5, 6], vec![0.002, 0.0029], vec![1.0, 1.0]);
        assert_eq!(Plateau::of(&flat, None).stable, Some(true));
        assert_eq!(Plateau::of(&flat, None).near, None);
        let short = result(vec![1, 2], vec![0.5, 0.4], vec![0.1, 0.1]);
        let p = Plateau::of(&short, Some(0.002));
        assert_eq!((p.stable, p.near, p.at_plateau_start), (None, None, None));
    }

    #[test]
    fn thesis_facts_per_operator() {
        assert_eq!(
            FIGURE_DESCRIPTORS.map(seed_offset),
            [0, 1, 2, 3],
            "Figure 4.3's row order"
        );
        let f = thesis_gmm_figures(OperatorKind::Klbo).unwrap();
        assert_eq!((f.histograms, f.residuals), ("5.2", "5.3"));
        assert!(thesis_gmm_figures(OperatorKind::Gl).is_none());
        assert_eq!(
            thesis_plateau(OperatorKind::Mflo, DescriptorName::Hks),
            Some(0.008)
        );
        assert_eq!(
            thesis_plateau(OperatorKind::Mflo, DescriptorName::Wks),
            Some(0.006)
        );
        assert_eq!(
            thesis_plateau(OperatorKind::Pcdl, DescriptorName::Wks),
            None
        );
    }
}
