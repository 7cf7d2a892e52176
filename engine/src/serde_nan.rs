//! JSON has no NaN: serde_json writes a non-finite `f64` as `null`. A field
//! that may hold NaN (the spread of a single specimen) reads `null` back as
//! NaN with `#[serde(deserialize_with = "engine::serde_nan::number")]`, and
//! says "number or null" in its JSON Schema with
//! `#[schemars(with = "engine::serde_nan::NumberOrNull")]`, so that a record
//! written with a NaN still loads and validates.

use serde::{Deserialize, Deserializer};

/// A number, or `null` for NaN.
pub fn number<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

/// The JSON Schema of such a field: a number or null, and required.
pub struct NumberOrNull;

impl schemars::JsonSchema for NumberOrNull {
    fn inline_schema() -> bool {
        true
    }

    fn schema_name() -> std::borrow::Cow<'static, str> {
        "NumberOrNull".into()
    }

    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({"type": ["number", "null"], "format": "double"})
    }
}
