//! JSON has no NaN: serde_json writes a NaN `f64` as `null`. Fields that
//! may be NaN (no columns measured, no stations on a track) read `null`
//! back as NaN with `#[serde(deserialize_with = "crate::geometry::serde_nan::f64_or_nan")]`.

use serde::{Deserialize, Deserializer};

/// A number, or NaN for `null`.
pub fn f64_or_nan<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
}

#[cfg(test)]
mod tests {
    #[derive(serde::Serialize, serde::Deserialize)]
    struct S {
        #[serde(deserialize_with = "super::f64_or_nan")]
        x: f64,
    }

    #[test]
    fn nan_survives_a_json_round_trip() {
        let text = serde_json::to_string(&S { x: f64::NAN }).expect("json");
        assert_eq!(text, r#"{"x":null}"#);
        let back: S = serde_json::from_str(&text).expect("reads");
        assert!(back.x.is_nan());
        let one: S = serde_json::from_str(r#"{"x":1.5}"#).expect("reads");
        assert_eq!(one.x, 1.5);
    }
}
