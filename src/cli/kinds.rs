//! Command-line parsers of the library's kind enums: the names, their spelling and their
//! help come from [`OperatorKind`] and [`DescriptorName`], the one definition of each.

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use shapeprint::descriptor::DescriptorName;
use shapeprint::operator::OperatorKind;

/// `--operator`: any of `kinds` (e.g. `&OperatorKind::ALL`), by its library name.
pub fn operator(kinds: &[OperatorKind]) -> impl TypedValueParser<Value = OperatorKind> {
    let values = kinds
        .iter()
        .map(|k| PossibleValue::new(k.name()).help(k.help()));
    PossibleValuesParser::new(values).try_map(|s| s.parse::<OperatorKind>())
}

/// `--operator` of the commands that need a triangle mesh: lbo, klbo, tufted.
pub fn mesh_operator() -> impl TypedValueParser<Value = OperatorKind> {
    operator(&MESH_OPERATORS)
}

/// The operators built on a mesh's faces.
pub const MESH_OPERATORS: [OperatorKind; 3] =
    [OperatorKind::Lbo, OperatorKind::Klbo, OperatorKind::Tufted];

/// `--operator`: every operator.
pub fn any_operator() -> impl TypedValueParser<Value = OperatorKind> {
    operator(&OperatorKind::ALL)
}

/// `--descriptor`: any descriptor, by its library name.
pub fn descriptor() -> impl TypedValueParser<Value = DescriptorName> {
    let values = DescriptorName::ALL
        .iter()
        .map(|d| PossibleValue::new(d.name()).help(d.help()));
    PossibleValuesParser::new(values).try_map(|s| s.parse::<DescriptorName>())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Probe {
        #[arg(long, value_parser = mesh_operator(), default_value_t = OperatorKind::Lbo)]
        operator: OperatorKind,
        #[arg(long, value_parser = descriptor())]
        descriptor: Vec<DescriptorName>,
    }

    #[test]
    fn parse_by_the_library_names_and_refuse_the_rest() {
        let p =
            Probe::try_parse_from(["x", "--descriptor", "iwks", "--descriptor", "gps"]).unwrap();
        assert_eq!(p.operator, OperatorKind::Lbo);
        assert_eq!(p.descriptor, [DescriptorName::Iwks, DescriptorName::Gps]);
        let p = Probe::try_parse_from(["x", "--operator", "tufted"]).unwrap();
        assert_eq!(p.operator, OperatorKind::Tufted);
        // A point-cloud operator is not offered where a mesh is needed.
        assert!(Probe::try_parse_from(["x", "--operator", "mflo"]).is_err());
        assert!(Probe::try_parse_from(["x", "--descriptor", "HKS"]).is_err());
    }
}
