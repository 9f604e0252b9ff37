//! Spectral descriptors (thesis sections 2.2, 3.2, 4.2.1, 7.3): from a shape's spectrum
//! (λᵢ, φᵢ) to a T×D matrix, one row per vertex (ShapeDNA: one row per shape).
//!
//! Each descriptor is one file, one parameter struct implementing [`Descriptor`]:
//! [`ShapeDnaParams`], [`GpsParams`], [`HksParams`], [`SiHksParams`], [`WksParams`],
//! [`IwksParams`]. [`DescriptorKind`] is the enum over all of them and
//! [`DescriptorParams`] the full stage: descriptor, then the curvature shift of eq. 4.1
//! ([`shift`]), then the log normalisation of section 7.3 ([`normalize`]).
//!
//! Every function here is pure: plain types in, a `faer::Mat<f64>` out, no I/O.
//! The exact formulas, sampling, defaults and which values come from the thesis are in
//! `docs/descriptors.md`.
//!
//! Eigenvalue conventions shared by all descriptors (see [`spectral`]):
//! - λ_max is the largest eigenvalue of the spectrum (the thesis's λ₃₀₀ / λ_k);
//! - an eigenvalue with |λ| ≤ `zero_tolerance`·λ_max is a *zero mode* (one per connected
//!   component, plus round-off) and is set to exactly 0;
//! - λ_f is the smallest eigenvalue that is not a zero mode (the thesis's λ₂ on a connected
//!   shape, and its λ_f in eq. 3.4);
//! - an eigenvalue below −`zero_tolerance`·λ_max is an error (an indefinite operator), never
//!   silently clamped.

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::spectrum::Spectrum;
use spectral::Prepared;

pub mod gps;
pub mod hks;
pub mod iwks;
pub mod normalize;
pub mod shapedna;
pub mod shift;
pub mod sihks;
pub mod spectral;
pub mod wks;

pub use gps::GpsParams;
pub use hks::{HksParams, HksScaling, TimeGrid};
pub use iwks::IwksParams;
pub use normalize::{
    LogNormMethod, LogNormParams, LogNormScope, log_normalize, rescale_to_unit_area,
};
pub use shapedna::{ShapeDnaNormalization, ShapeDnaParams};
pub use shift::{ShiftMean, ShiftParams, curvature_shift};
pub use sihks::SiHksParams;
pub use wks::{Band, BandPass, WksEnergyRange, WksParams};

/// Default relative threshold below which an eigenvalue counts as zero: |λ| ≤ 1e-8·λ_max.
/// Not from the thesis (it does not discuss round-off); see `docs/descriptors.md`.
pub const DEFAULT_ZERO_TOLERANCE: f64 = 1e-8;

/// Errors of the descriptor stage. Each names the parameter, index or entry at fault.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DescriptorError {
    #[error("{descriptor} parameter `{field}` = {value}: expected {expected}")]
    InvalidParameter {
        descriptor: &'static str,
        field: &'static str,
        value: String,
        expected: &'static str,
    },
    #[error("spectrum has {values} eigenvalues but {vectors} eigenvector columns")]
    SpectrumShape { values: usize, vectors: usize },
    #[error("spectrum has no eigenpairs")]
    EmptySpectrum,
    #[error("eigenvectors have {rows} rows but the mass has {mass} entries")]
    MassLength { rows: usize, mass: usize },
    #[error("mass entry {index} is {value}, expected finite and > 0")]
    NonPositiveMass { index: usize, value: f64 },
    #[error("eigenvalue {index} is {value}, expected finite")]
    NonFiniteEigenvalue { index: usize, value: f64 },
    #[error("eigenvector entry (vertex {row}, eigenpair {col}) is not finite")]
    NonFiniteEigenvector { row: usize, col: usize },
    #[error(
        "eigenvalue {index} is {value}, below −{tolerance}·λ_max: the operator is not positive semi-definite"
    )]
    NegativeEigenvalue {
        index: usize,
        value: f64,
        tolerance: f64,
    },
    #[error("every eigenvalue is (numerically) zero: {descriptor} needs at least one λ > 0")]
    NoNonZeroEigenvalue { descriptor: &'static str },
    #[error("{descriptor} needs {needed} {what} but the spectrum has {available}")]
    TooFewEigenpairs {
        descriptor: &'static str,
        what: &'static str,
        needed: usize,
        available: usize,
    },
    #[error(
        "{descriptor}: the sampling range [{low}, {high}] is a single point (λ_f = λ_max, e.g. k = 2); \
         its filter width would be 0"
    )]
    DegenerateRange {
        descriptor: &'static str,
        low: f64,
        high: f64,
    },
    #[error(
        "{descriptor}: heat value at vertex {vertex}, time sample {sample} is {value}; its log is undefined"
    )]
    NonPositiveHeat {
        descriptor: &'static str,
        vertex: usize,
        sample: usize,
        value: f64,
    },
    #[error("curvature has {curvature} entries but the spectrum has {vertices} vertices")]
    CurvatureLength { curvature: usize, vertices: usize },
    #[error("curvature entry {index} is {value}, expected finite")]
    NonFiniteCurvature { index: usize, value: f64 },
    #[error("the curvature shift is enabled but no curvature was given")]
    MissingCurvature,
    #[error(
        "log normalisation: descriptor value at (row {row}, column {col}) is {value}; \
         ln(x + ε) with ε = {epsilon} needs x + ε > 0 (use method = \"range\" for data with \
         negative values)"
    )]
    NonPositiveLogArgument {
        row: usize,
        col: usize,
        value: f64,
        epsilon: f64,
    },
    #[error("descriptor value at (row {row}, column {col}) is {value}, expected finite")]
    NonFiniteValue { row: usize, col: usize, value: f64 },
}

/// What a descriptor reads besides the spectrum.
#[derive(Debug, Clone, Copy)]
pub struct DescriptorContext<'a> {
    /// Diagonal of the mass matrix M (the vertex areas), one entry per vertex.
    pub mass: &'a [f64],
}

/// One spectral descriptor. Implemented by each parameter struct: its name, parameter
/// check, output width, zero tolerance and its values on a validated spectrum;
/// [`Descriptor::compute`] runs the checks first.
pub trait Descriptor {
    /// Short lower-case name (`"hks"`, `"wks"`, ...), as in TOML and error messages.
    fn name(&self) -> &'static str;
    /// Check the parameters other than `zero_tolerance`; the error names the field.
    fn check_options(&self) -> Result<(), DescriptorError>;
    /// Check every parameter; the error names the field.
    fn validate(&self) -> Result<(), DescriptorError> {
        self.check_options()?;
        check_zero_tolerance(self.name(), self.zero_tolerance())
    }
    /// Number of columns D of the output for a spectrum with these eigenvalues.
    fn dims(&self, eigenvalues: &[f64]) -> usize;
    /// True if the output has one row per vertex; false for shape-level descriptors
    /// (ShapeDNA: a single row), which the per-vertex curvature shift does not apply to.
    fn per_vertex(&self) -> bool {
        true
    }
    /// |λ| ≤ zero_tolerance·λ_max is a zero mode.
    fn zero_tolerance(&self) -> f64;
    /// The plain descriptor of a spectrum that passed [`spectral::prepare`].
    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError>;
    /// The plain descriptor (no shift, no normalisation): T×D, T = vertices (or 1). Checks
    /// the parameters, then the spectrum against the mass, and classifies its zero modes.
    fn compute(
        &self,
        spectrum: &Spectrum,
        ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        self.validate()?;
        let p = spectral::prepare(spectrum, ctx.mass, self.zero_tolerance(), self.name())?;
        self.of_prepared(&p, ctx)
    }
}

/// Every descriptor, tagged by `kind` in TOML: `{ kind = "iwks", variance = 2.5 }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind")]
pub enum DescriptorKind {
    #[serde(rename = "shapedna")]
    ShapeDna(ShapeDnaParams),
    #[serde(rename = "gps")]
    Gps(GpsParams),
    #[serde(rename = "hks")]
    Hks(HksParams),
    #[serde(rename = "sihks")]
    SiHks(SiHksParams),
    #[serde(rename = "wks")]
    Wks(WksParams),
    #[serde(rename = "iwks")]
    Iwks(IwksParams),
}

impl DescriptorKind {
    fn inner(&self) -> &dyn Descriptor {
        match self {
            DescriptorKind::ShapeDna(p) => p,
            DescriptorKind::Gps(p) => p,
            DescriptorKind::Hks(p) => p,
            DescriptorKind::SiHks(p) => p,
            DescriptorKind::Wks(p) => p,
            DescriptorKind::Iwks(p) => p,
        }
    }
}

impl Descriptor for DescriptorKind {
    fn name(&self) -> &'static str {
        self.inner().name()
    }
    fn check_options(&self) -> Result<(), DescriptorError> {
        self.inner().check_options()
    }
    fn dims(&self, eigenvalues: &[f64]) -> usize {
        self.inner().dims(eigenvalues)
    }
    fn per_vertex(&self) -> bool {
        self.inner().per_vertex()
    }
    fn zero_tolerance(&self) -> f64 {
        self.inner().zero_tolerance()
    }
    fn of_prepared(
        &self,
        p: &Prepared<'_>,
        ctx: &DescriptorContext,
    ) -> Result<Mat<f64>, DescriptorError> {
        self.inner().of_prepared(p, ctx)
    }
}

/// The whole descriptor stage: the spectrum rescaled to unit total mass (on by default),
/// `signature`, then the curvature shift (eq. 4.1, on by default as in the thesis), then
/// the log normalisation (section 7.3, off by default; the thesis uses it for MFLO
/// descriptors only).
///
/// TOML: `signature = { kind = "wks" }`, `shift = { m = 0.5 }`,
/// `log_normalization = { enabled = true }`, `unit_mass = false`. `signature` is required.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DescriptorParams {
    pub signature: DescriptorKind,
    #[serde(default)]
    pub shift: ShiftParams,
    #[serde(default)]
    pub log_normalization: LogNormParams,
    /// Rescale the spectrum to unit total mass S = Σ M before the signature: λ·S, φ·√S,
    /// M/S, the spectrum of the same shape scaled to unit area (not from the thesis; the
    /// thesis is silent on scale). Without it a point-cloud operator with one unit of mass
    /// per point (GL, WGL, MFLO) gives φ² ≈ 1/n, so HKS/WKS/IWKS values of order 1/n beside
    /// which the curvature shift (m = 0.3) is everything. A no-op (bit for bit) when S is 1
    /// to within 1e-12, as for meshes under `operator.unit_area`. Default on.
    #[serde(default = "unit_mass_default")]
    pub unit_mass: bool,
}

fn unit_mass_default() -> bool {
    true
}

/// Relative tolerance below which a total mass counts as 1 (no rescaling).
const UNIT_MASS_TOL: f64 = 1e-12;

impl DescriptorParams {
    /// `signature` with the default shift (m = 0.3), no log normalisation, unit total mass.
    pub fn new(signature: DescriptorKind) -> Self {
        DescriptorParams {
            signature,
            shift: ShiftParams::default(),
            log_normalization: LogNormParams::default(),
            unit_mass: unit_mass_default(),
        }
    }

    /// Validate the descriptor, shift and normalisation parameters.
    pub fn validate(&self) -> Result<(), DescriptorError> {
        self.signature.validate()?;
        self.shift.validate()?;
        self.log_normalization.validate()
    }

    /// Output columns for a spectrum with these eigenvalues.
    pub fn dims(&self, eigenvalues: &[f64]) -> usize {
        self.signature.dims(eigenvalues)
    }

    /// Descriptor of one shape. `curvature` is the per-vertex maximum principal curvature
    /// k₁ (needed when the shift is enabled and the descriptor is per-vertex); `mass` is the
    /// diagonal of M.
    ///
    /// Order: unit total mass (if `unit_mass`) → plain descriptor → `+ S(x)` on every
    /// column (eq. 4.1; skipped for ShapeDNA, which has no vertices) → log normalisation
    /// (if enabled; SI-HKS only when `include_sihks`).
    pub fn compute(
        &self,
        spectrum: &Spectrum,
        curvature: Option<&[f64]>,
        mass: &[f64],
    ) -> Result<Mat<f64>, DescriptorError> {
        self.validate()?;
        let total: f64 = mass.iter().sum();
        let rescaled;
        let (spectrum, mass) = if self.unit_mass && (total - 1.0).abs() > UNIT_MASS_TOL {
            rescaled = rescale_to_unit_area(spectrum, mass);
            (&rescaled.0, &rescaled.1[..])
        } else {
            (spectrum, mass)
        };
        let ctx = DescriptorContext { mass };
        let mut out = self.signature.compute(spectrum, &ctx)?;
        if self.shift.enabled && self.signature.per_vertex() {
            let k1 = curvature.ok_or(DescriptorError::MissingCurvature)?;
            let s = curvature_shift(k1, mass, &self.shift)?;
            if s.len() != out.nrows() {
                return Err(DescriptorError::CurvatureLength {
                    curvature: s.len(),
                    vertices: out.nrows(),
                });
            }
            shift::add_to_columns(&mut out, &s);
        }
        let is_sihks = matches!(self.signature, DescriptorKind::SiHks(_));
        if self.log_normalization.enabled && (!is_sihks || self.log_normalization.include_sihks) {
            log_normalize(&mut out, &self.log_normalization)?;
        }
        spectral::check_finite(&out)?;
        Ok(out)
    }
}

/// `InvalidParameter` for `field` of `descriptor`.
pub(crate) fn invalid(
    descriptor: &'static str,
    field: &'static str,
    value: impl std::fmt::Display,
    expected: &'static str,
) -> DescriptorError {
    DescriptorError::InvalidParameter {
        descriptor,
        field,
        value: value.to_string(),
        expected,
    }
}

/// Validate a relative zero tolerance.
pub(crate) fn check_zero_tolerance(
    descriptor: &'static str,
    tol: f64,
) -> Result<(), DescriptorError> {
    if tol.is_finite() && (0.0..1.0).contains(&tol) {
        Ok(())
    } else {
        Err(invalid(
            descriptor,
            "zero_tolerance",
            tol,
            "a finite value in [0, 1)",
        ))
    }
}

/// Refuse an optional eigenpair count of `Some(0)` (`None` means all).
pub(crate) fn check_count(
    descriptor: &'static str,
    count: Option<usize>,
) -> Result<(), DescriptorError> {
    if count == Some(0) {
        return Err(invalid(descriptor, "count", 0, "≥ 1 (or absent for all)"));
    }
    Ok(())
}

/// The number of `what` a descriptor uses: `count`, or all `available` when `None`;
/// an error if more are asked for than the spectrum has.
pub(crate) fn take_count(
    descriptor: &'static str,
    what: &'static str,
    count: Option<usize>,
    available: usize,
) -> Result<usize, DescriptorError> {
    let needed = count.unwrap_or(available);
    if needed > available {
        return Err(DescriptorError::TooFewEigenpairs {
            descriptor,
            what,
            needed,
            available,
        });
    }
    Ok(needed)
}

/// The name of every descriptor: the one list, spelt as in TOML (`[descriptor] kind =
/// "..."`), in cache keys and on the command line (`--descriptor ...`), with the help
/// text the command line shows. [`DescriptorKind`] carries the options of each.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DescriptorName {
    Shapedna,
    Gps,
    Hks,
    Sihks,
    Wks,
    Iwks,
}

/// A name that is no [`DescriptorName`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown descriptor `{0}` (expected one of {names})", names = DescriptorName::names())]
pub struct UnknownDescriptor(pub String);

impl DescriptorName {
    /// Every descriptor, in the order of the documentation and the command-line help.
    pub const ALL: [DescriptorName; 6] = [
        DescriptorName::Shapedna,
        DescriptorName::Gps,
        DescriptorName::Hks,
        DescriptorName::Sihks,
        DescriptorName::Wks,
        DescriptorName::Iwks,
    ];

    /// The name as written in TOML, cache keys and on the command line (the serde
    /// spelling, and the `kind` tag of [`DescriptorKind`]; a unit test checks they agree).
    pub fn name(self) -> &'static str {
        match self {
            DescriptorName::Shapedna => "shapedna",
            DescriptorName::Gps => "gps",
            DescriptorName::Hks => "hks",
            DescriptorName::Sihks => "sihks",
            DescriptorName::Wks => "wks",
            DescriptorName::Iwks => "iwks",
        }
    }

    /// The descriptor with its default options (as `{ kind = "<name>" }` in TOML).
    pub fn with_defaults(self) -> DescriptorKind {
        match self {
            DescriptorName::Shapedna => DescriptorKind::ShapeDna(ShapeDnaParams::default()),
            DescriptorName::Gps => DescriptorKind::Gps(GpsParams::default()),
            DescriptorName::Hks => DescriptorKind::Hks(HksParams::default()),
            DescriptorName::Sihks => DescriptorKind::SiHks(SiHksParams::default()),
            DescriptorName::Wks => DescriptorKind::Wks(WksParams::default()),
            DescriptorName::Iwks => DescriptorKind::Iwks(IwksParams::default()),
        }
    }

    /// Every name, comma-separated (for messages).
    pub fn names() -> String {
        DescriptorName::ALL.map(DescriptorName::name).join(", ")
    }

    /// One line of help: what the descriptor is.
    pub fn help(self) -> &'static str {
        match self {
            DescriptorName::Shapedna => {
                "ShapeDNA: the eigenvalues, one row per shape (Reuter et al. 2006)"
            }
            DescriptorName::Gps => "Global point signature (thesis eq. 2.7; Rustamov 2007)",
            DescriptorName::Hks => "Heat kernel signature (thesis eq. 2.9; Sun et al. 2009)",
            DescriptorName::Sihks => {
                "Scale-invariant HKS (thesis eq. 2.10–2.14; Bronstein and Kokkinos 2010)"
            }
            DescriptorName::Wks => {
                "Wave kernel signature (thesis eq. 2.16–2.17; Aubry et al. 2011)"
            }
            DescriptorName::Iwks => "Improved WKS (thesis eq. 3.4; Limberger and Wilson 2015)",
        }
    }
}

impl std::fmt::Display for DescriptorName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for DescriptorName {
    type Err = UnknownDescriptor;
    fn from_str(s: &str) -> Result<Self, UnknownDescriptor> {
        DescriptorName::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownDescriptor(s.to_string()))
    }
}

#[cfg(test)]
mod name_tests {
    use super::*;

    #[test]
    fn names_are_the_serde_spelling_and_the_kind_tag() {
        for d in DescriptorName::ALL {
            assert_eq!(
                serde_json::to_string(&d).unwrap(),
                format!("\"{}\"", d.name())
            );
            assert_eq!(d.name().parse::<DescriptorName>(), Ok(d));
            // The tag of the options-carrying enum is the same word.
            let kind: DescriptorKind =
                serde_json::from_value(serde_json::json!({ "kind": d.name() })).unwrap();
            assert_eq!(kind.name(), d.name());
            // The defaults are those of TOML's `{ kind = "<name>" }`.
            assert_eq!(kind, d.with_defaults());
        }
        assert!("HKS".parse::<DescriptorName>().is_err());
    }
}
