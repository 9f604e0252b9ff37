//! The stages of the `retrieval` pipeline (thesis chapters 2–5): one file per stage.
//!
//! ```text
//! load ─ operator ─ spectrum ─ descriptor ─┬─ dictionary (dataset) ─┐
//!            └──────────────────────────────┴────────── encoding ───┴─ distance (dataset) ─ score (dataset)
//! ```
//!
//! Sections and their keys are documented in `docs/experiments.md`. A section whose
//! method has a `kind` holds the options of each kind in a table named after it
//! (`[descriptor] kind = "iwks"` with `iwks = { variance = 5.0 }`); only the selected
//! kind's table enters the stage's canonical parameters (with every default written
//! out), so cells that differ only in another kind's options share their nodes.
//!
//! The stages do the I/O the pipeline needs at its edges (reading a shape file in `load`,
//! the class and pose files in `score`); everything between calls the pure numeric
//! modules.

pub mod codec;
pub mod descriptor;
pub mod dictionary;
pub mod distance;
pub mod encoding;
pub mod load;
pub mod operator;
pub mod report;
pub mod score;
pub mod spectrum;

use serde::Serialize;
use serde::de::DeserializeOwned;

/// The library's internally tagged enum (`{ kind = "...", fields }`) from a kind and
/// the (serialised) options of that kind.
pub fn tagged<T: DeserializeOwned>(
    kind: &str,
    options: Option<serde_json::Value>,
) -> Result<T, String> {
    let mut obj = match options {
        None | Some(serde_json::Value::Null) => serde_json::Map::new(),
        Some(serde_json::Value::Object(m)) => m,
        Some(other) => {
            return Err(format!(
                "options of `{kind}`: expected a table, got {other}"
            ));
        }
    };
    obj.insert("kind".into(), serde_json::Value::String(kind.to_string()));
    serde_json::from_value(serde_json::Value::Object(obj)).map_err(|e| format!("{kind}: {e}"))
}

/// The kind and the remaining fields of an internally tagged enum value.
pub(crate) fn untag<T: Serialize>(value: &T) -> (String, serde_json::Value) {
    let mut v = serde_json::to_value(value).unwrap_or(serde_json::Value::Null);
    let kind = match &mut v {
        serde_json::Value::Object(m) => m
            .remove("kind")
            .and_then(|k| k.as_str().map(str::to_string))
            .unwrap_or_default(),
        _ => String::new(),
    };
    (kind, v)
}

/// The canonical form of a kind-tagged method: `{ kind, <kind>: { options } }`, the
/// shape of the TOML section (other fields may be added by the caller).
pub(crate) fn kind_table<T: Serialize>(value: &T) -> serde_json::Map<String, serde_json::Value> {
    let (kind, fields) = untag(value);
    let mut m = serde_json::Map::new();
    m.insert("kind".into(), serde_json::Value::String(kind.clone()));
    m.insert(kind, fields);
    m
}

/// Serialise an option table for [`tagged`].
pub(crate) fn options_json<T: Serialize>(t: &Option<T>) -> Option<serde_json::Value> {
    t.as_ref().and_then(|x| serde_json::to_value(x).ok())
}

/// postcard encoding of small structured values (cannot fail for our types; an error
/// would show up as a decode failure and a recomputation).
pub(crate) fn postcard_bytes<T: Serialize>(v: &T) -> Vec<u8> {
    postcard::to_stdvec(v).unwrap_or_default()
}

pub(crate) fn postcard_value<T: DeserializeOwned>(b: &[u8]) -> Result<T, String> {
    postcard::from_bytes(b).map_err(|e| format!("undecodable value: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::descriptor::DescriptorKind;

    #[test]
    fn tagged_and_untag_are_inverse() {
        let d: DescriptorKind =
            tagged("iwks", Some(serde_json::json!({ "variance": 2.5 }))).unwrap();
        let (k, fields) = untag(&d);
        assert_eq!(k, "iwks");
        assert_eq!(fields["variance"], serde_json::json!(2.5));
        let again: DescriptorKind = tagged(&k, Some(fields)).unwrap();
        assert_eq!(again, d);
        assert!(tagged::<DescriptorKind>("nope", None).is_err());
    }
}
