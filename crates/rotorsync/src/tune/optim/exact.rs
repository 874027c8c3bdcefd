//! Lossless serde representation of floating-point checkpoint data.
//!
//! Checkpoints must restore bit-identical optimizer states, even after a trip
//! through JSON or TOML text. Decimal floats do not guarantee that (serde_json
//! parses some 17-digit decimals one ulp off unless its `float_roundtrip`
//! feature is on, and neither format can hold NaN or infinities), so every
//! `f64` of an optimizer's dynamic state is stored as the 16 hexadecimal digits
//! of its IEEE-754 bit pattern, e.g. `0.5` as `"3fe0000000000000"`. Seeds are
//! stored the same way because TOML integers stop at `i64::MAX`.
//!
//! Configurations (whose floats are usually typed by people, but may be
//! computed) are stored as their ordinary serde form with every float replaced
//! by `"0x"` and its 16 hexadecimal digits.
//!
//! Use as `#[serde(with = "super::exact")]` on a field whose type implements
//! [`Exact`].

use serde::de::{DeserializeOwned, Error as _};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A value with a lossless, text-safe serde representation.
pub(crate) trait Exact: Sized {
    /// The representation actually serialised.
    type Repr: Serialize + DeserializeOwned;
    /// Converts to the representation.
    fn to_repr(&self) -> Self::Repr;
    /// Converts back; the error names what was malformed.
    fn from_repr(repr: Self::Repr) -> Result<Self, String>;
}

fn parse_hex(s: &str) -> Result<u64, String> {
    if s.len() != 16 || !s.bytes().all(|b| b.is_ascii_hexdigit()) {
        return Err(format!("expected 16 hexadecimal digits, found {s:?}"));
    }
    u64::from_str_radix(s, 16).map_err(|_| format!("expected 16 hexadecimal digits, found {s:?}"))
}

impl Exact for f64 {
    type Repr = String;
    fn to_repr(&self) -> String {
        format!("{:016x}", self.to_bits())
    }
    fn from_repr(repr: String) -> Result<Self, String> {
        parse_hex(&repr).map(f64::from_bits)
    }
}

impl Exact for u64 {
    type Repr = String;
    fn to_repr(&self) -> String {
        format!("{self:016x}")
    }
    fn from_repr(repr: String) -> Result<Self, String> {
        parse_hex(&repr)
    }
}

impl<T: Exact> Exact for Vec<T> {
    type Repr = Vec<T::Repr>;
    fn to_repr(&self) -> Self::Repr {
        self.iter().map(Exact::to_repr).collect()
    }
    fn from_repr(repr: Self::Repr) -> Result<Self, String> {
        repr.into_iter().map(T::from_repr).collect()
    }
}

impl<T: Exact> Exact for Option<T> {
    type Repr = Option<T::Repr>;
    fn to_repr(&self) -> Self::Repr {
        self.as_ref().map(Exact::to_repr)
    }
    fn from_repr(repr: Self::Repr) -> Result<Self, String> {
        repr.map(T::from_repr).transpose()
    }
}

/// Replaces every floating-point number in `value` by `"0x<16 hex digits>"`.
pub(crate) fn encode_floats(value: serde_json::Value) -> serde_json::Value {
    use serde_json::Value;
    match value {
        Value::Number(n) if n.is_f64() => {
            Value::String(format!("0x{}", n.as_f64().unwrap_or(f64::NAN).to_repr()))
        }
        Value::Array(items) => Value::Array(items.into_iter().map(encode_floats).collect()),
        Value::Object(map) => Value::Object(
            map.into_iter()
                .map(|(k, v)| (k, encode_floats(v)))
                .collect(),
        ),
        other => other,
    }
}

/// Inverse of [`encode_floats`].
pub(crate) fn decode_floats(value: serde_json::Value) -> Result<serde_json::Value, String> {
    use serde_json::Value;
    Ok(match value {
        Value::String(s) if s.len() == 18 && s.starts_with("0x") => {
            let x = f64::from_repr(s[2..].to_string())?;
            Value::Number(
                serde_json::Number::from_f64(x).ok_or_else(|| format!("non-finite float {s}"))?,
            )
        }
        Value::Array(items) => Value::Array(
            items
                .into_iter()
                .map(decode_floats)
                .collect::<Result<_, _>>()?,
        ),
        Value::Object(map) => Value::Object(
            map.into_iter()
                .map(|(k, v)| decode_floats(v).map(|v| (k, v)))
                .collect::<Result<_, _>>()?,
        ),
        other => other,
    })
}

/// Implements [`Exact`] for configuration types through [`encode_floats`];
/// each optimizer's file invokes it for its configuration.
macro_rules! exact_via_json {
    ($($t:ty),*) => {$(
        impl $crate::tune::optim::exact::Exact for $t {
            type Repr = serde_json::Value;
            fn to_repr(&self) -> serde_json::Value {
                $crate::tune::optim::exact::encode_floats(
                    serde_json::to_value(self).unwrap_or(serde_json::Value::Null),
                )
            }
            fn from_repr(repr: serde_json::Value) -> Result<Self, String> {
                serde_json::from_value($crate::tune::optim::exact::decode_floats(repr)?)
                    .map_err(|e| e.to_string())
            }
        }
    )*};
}
pub(crate) use exact_via_json;

/// The 16 hexadecimal digits of the bit pattern of `v`, as checkpoints store
/// floats (`0.5` is `"3fe0000000000000"`).
pub fn hex_bits(v: f64) -> String {
    v.to_repr()
}

/// Serialises `value` through its [`Exact`] representation.
pub(crate) fn serialize<T: Exact, S: Serializer>(
    value: &T,
    serializer: S,
) -> Result<S::Ok, S::Error> {
    value.to_repr().serialize(serializer)
}

/// Deserialises a value from its [`Exact`] representation.
pub(crate) fn deserialize<'de, T: Exact, D: Deserializer<'de>>(
    deserializer: D,
) -> Result<T, D::Error> {
    let repr = T::Repr::deserialize(deserializer)?;
    T::from_repr(repr).map_err(D::Error::custom)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_round_trip_bit_exactly_including_non_finite() {
        let values = vec![
            0.1 + 0.2,
            -0.0,
            f64::NAN,
            f64::INFINITY,
            f64::MIN_POSITIVE / 3.0,
            1e300,
        ];
        let repr = values.to_repr();
        let text = serde_json::to_string(&repr).unwrap();
        let back: Vec<String> = serde_json::from_str(&text).unwrap();
        let restored = Vec::<f64>::from_repr(back).unwrap();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&values), bits(&restored));
        assert_eq!(0.5f64.to_repr(), "3fe0000000000000");
    }

    #[test]
    fn configs_round_trip_bit_exactly_through_text() {
        // 0.1 + 0.2 is one of the many decimals serde_json's default parser
        // would read back one ulp off.
        let config = super::super::GaConfig {
            crossover_fraction: 0.1 + 0.2 + 0.3,
            mutation_probability: Some(1.0 / 3.0),
            eta_c: 15.000000000000002,
            ..super::super::GaConfig::default()
        };
        let text = serde_json::to_string(&config.to_repr()).unwrap();
        assert!(text.contains("\"selection\":\"tournament\""), "{text}");
        let back = super::super::GaConfig::from_repr(serde_json::from_str(&text).unwrap()).unwrap();
        assert_eq!(
            back.crossover_fraction.to_bits(),
            config.crossover_fraction.to_bits()
        );
        assert_eq!(back, config);
        assert!(super::super::GaConfig::from_repr(serde_json::json!({"eta_c": "0xzz"})).is_err());
    }

    #[test]
    fn malformed_hex_is_an_error() {
        assert!(f64::from_repr("3fe".to_string()).is_err());
        assert!(f64::from_repr("zzzzzzzzzzzzzzzz".to_string()).is_err());
        assert!(u64::from_repr("+fffffffffffffff".to_string()).is_err());
    }
}
