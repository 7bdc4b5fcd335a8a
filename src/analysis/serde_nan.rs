//! Serde helper for the studies' results: an array of f64 whose NaN entries (the
//! extremes of a diverged member) travel as `null`, since JSON has no NaN. Use with
//! `#[serde(with = "crate::analysis::serde_nan")]`.

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Serializes NaN as null.
pub fn serialize<S: Serializer, const N: usize>(v: &[f64; N], s: S) -> Result<S::Ok, S::Error> {
    let o: Vec<Option<f64>> = v.iter().map(|x| (!x.is_nan()).then_some(*x)).collect();
    o.serialize(s)
}

/// Deserializes null as NaN.
pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
    let o: Vec<Option<f64>> = Vec::deserialize(d)?;
    if o.len() != N {
        return Err(serde::de::Error::invalid_length(
            o.len(),
            &"an array of amplitudes",
        ));
    }
    Ok(std::array::from_fn(|i| o[i].unwrap_or(f64::NAN)))
}

/// The same for one f64: NaN travels as `null`. Use with
/// `#[serde(with = "crate::analysis::serde_nan::scalar")]`.
pub mod scalar {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// Serializes NaN as null.
    pub fn serialize<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
        (!v.is_nan()).then_some(*v).serialize(s)
    }

    /// Deserializes null as NaN.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}
