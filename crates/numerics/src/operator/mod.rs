//! Laplace operators: each builds a pair (W, M) for the generalized eigenproblem
//! W φ = λ M φ, W symmetric positive semi-definite, M diagonal positive.

use faer::sparse::SparseColMat;

/// A discretised Laplace operator as the pair the eigensolver takes.
#[derive(Debug, Clone)]
pub struct LaplaceOperator {
    /// Stiffness W (n × n, symmetric positive semi-definite, both triangles stored).
    pub stiffness: SparseColMat<usize, f64>,
    /// Diagonal of the mass matrix M (n entries, all > 0).
    pub mass: Vec<f64>,
}

pub mod cloud;
pub mod gl;
pub mod intrinsic;
pub mod klbo;
pub mod lbo;
pub mod mflo;
pub mod pbmht;
pub mod pcdl;
pub mod tufted;
pub mod tufted_cloud;
pub mod wgl;

/// Every Laplace operator shapeprint builds: the one list of their names, spelt as in
/// TOML (`[operator] kind = "..."`), in cache keys and on the command line
/// (`--operator ...`), with the help text the command line shows.
#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize, Default,
)]
#[serde(rename_all = "kebab-case")]
pub enum OperatorKind {
    /// Cotangent Laplace–Beltrami operator (thesis 2.1).
    #[default]
    Lbo,
    /// Kinetic LBO (thesis chapter 5).
    Klbo,
    /// Tufted Laplacian (Sharp & Crane 2020): intrinsic Delaunay on the tufted cover,
    /// defined on non-manifold meshes; on a point cloud, that of the soup of its local
    /// triangulations (robust-laplacian's `point_cloud_laplacian`).
    Tufted,
    /// Point-cloud graph Laplacian (thesis eq. 7.1–7.3).
    Gl,
    /// Heat-kernel weighted graph Laplacian (eq. 7.6).
    Wgl,
    /// Mesh-free Laplace operator (eq. 7.11–7.12).
    Mflo,
    /// PCDLaplace (Belkin, Sun & Wang 2009).
    Pcdl,
    /// Point-based manifold harmonics (Liu et al. 2012).
    Pbmht,
}

/// A name that is no [`OperatorKind`].
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown operator `{0}` (expected one of {names})", names = OperatorKind::names())]
pub struct UnknownOperator(pub String);

impl OperatorKind {
    /// Every kind, in the order of the documentation and the command-line help.
    pub const ALL: [OperatorKind; 8] = [
        OperatorKind::Lbo,
        OperatorKind::Klbo,
        OperatorKind::Tufted,
        OperatorKind::Gl,
        OperatorKind::Wgl,
        OperatorKind::Mflo,
        OperatorKind::Pcdl,
        OperatorKind::Pbmht,
    ];

    /// The name as written in TOML, cache keys and on the command line (the serde
    /// spelling; a unit test checks they agree).
    pub fn name(self) -> &'static str {
        match self {
            OperatorKind::Lbo => "lbo",
            OperatorKind::Klbo => "klbo",
            OperatorKind::Tufted => "tufted",
            OperatorKind::Gl => "gl",
            OperatorKind::Wgl => "wgl",
            OperatorKind::Mflo => "mflo",
            OperatorKind::Pcdl => "pcdl",
            OperatorKind::Pbmht => "pbmht",
        }
    }

    /// Every name, comma-separated (for messages).
    pub fn names() -> String {
        OperatorKind::ALL.map(OperatorKind::name).join(", ")
    }

    /// The operator's name in titles and messages.
    pub fn label(self) -> &'static str {
        match self {
            OperatorKind::Lbo => "LBO",
            OperatorKind::Klbo => "KLBO",
            OperatorKind::Tufted => "tufted Laplacian",
            OperatorKind::Gl => "GL",
            OperatorKind::Wgl => "WGL",
            OperatorKind::Mflo => "MFLO",
            OperatorKind::Pcdl => "PCDLaplace",
            OperatorKind::Pbmht => "PB-MHT",
        }
    }

    /// One line of help: what the operator is and where it comes from.
    pub fn help(self) -> &'static str {
        match self {
            OperatorKind::Lbo => {
                "Cotangent Laplace–Beltrami operator with the mixed Voronoi mass (thesis 2.1)"
            }
            OperatorKind::Klbo => "Kinetic LBO: W φ = λ A K φ, K = diag(max(ε, H)) (thesis ch. 5)",
            OperatorKind::Tufted => {
                "Tufted Laplacian (Sharp & Crane 2020): intrinsic Delaunay on the tufted cover, \
                 for non-manifold meshes; on a point cloud, that of its local triangulations"
            }
            OperatorKind::Gl => "Graph Laplacian D − A of the symmetrised kNN graph (thesis 7.1)",
            OperatorKind::Wgl => "Heat-kernel weighted graph Laplacian (thesis eq. 7.6)",
            OperatorKind::Mflo => "Mesh-free Laplace operator (thesis 7.2)",
            OperatorKind::Pcdl => {
                "PCDLaplace (Belkin, Sun & Wang 2009): heat kernel with local-Delaunay areas"
            }
            OperatorKind::Pbmht => {
                "Point-based manifold harmonics (Liu et al. 2012): tangent-plane Voronoi areas"
            }
        }
    }

    /// Whether the operator works on points (a mesh gives its vertices).
    pub fn on_points(self) -> bool {
        matches!(
            self,
            OperatorKind::Gl
                | OperatorKind::Wgl
                | OperatorKind::Mflo
                | OperatorKind::Pcdl
                | OperatorKind::Pbmht
        )
    }

    /// Whether the operator can be built on a point cloud: the point-cloud kinds, and the
    /// tufted Laplacian (whose cloud variant builds local triangulations first; on a mesh
    /// it uses the mesh's faces).
    pub fn accepts_clouds(self) -> bool {
        self.on_points() || self == OperatorKind::Tufted
    }
}

impl std::fmt::Display for OperatorKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for OperatorKind {
    type Err = UnknownOperator;
    fn from_str(s: &str) -> Result<Self, UnknownOperator> {
        OperatorKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| UnknownOperator(s.to_string()))
    }
}

#[cfg(test)]
mod kind_tests {
    use super::OperatorKind;

    #[test]
    fn names_are_the_serde_spelling_and_parse_back() {
        let mut seen = std::collections::HashSet::new();
        for k in OperatorKind::ALL {
            assert_eq!(
                serde_json::to_string(&k).unwrap(),
                format!("\"{}\"", k.name())
            );
            let back: OperatorKind = serde_json::from_str(&format!("\"{}\"", k.name())).unwrap();
            assert_eq!(back, k);
            assert_eq!(k.name().parse::<OperatorKind>(), Ok(k));
            assert!(seen.insert(k.name()), "{} listed twice", k.name());
        }
        assert!("LBO".parse::<OperatorKind>().is_err());
        assert_eq!(OperatorKind::default(), OperatorKind::Lbo);
    }
}
