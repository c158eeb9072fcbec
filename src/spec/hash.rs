//! A cell's identity: its resolved form as canonical JSON, hashed with BLAKE3.
//!
//! Canonical JSON here: object keys sorted (byte order), no whitespace, strings escaped as
//! serde_json does, integers in decimal, floats printed shortest-roundtrip (ryu, as serde_json
//! prints them: `0.995`, `1e-12`, `1.0`). Non-finite floats are refused: they have no JSON
//! form, and a spec never needs one.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use serde_json::Value;

/// Characters of the short hash shown in listings and used as the cell's directory name.
pub const SHORT_HASH_LEN: usize = 12;

/// A value that cannot be written as canonical JSON.
#[derive(Debug, thiserror::Error)]
pub enum CanonicalError {
    /// serde_json refused the value (a map with non-string keys, ...).
    #[error("cannot serialise to JSON: {0}")]
    Json(#[from] serde_json::Error),
    /// A NaN or infinite float (serde_json would silently turn it into `null`).
    #[error("non-finite float at {0}")]
    NonFinite(String),
}

/// Serialises `value` as canonical JSON.
pub fn canonical_json<T: Serialize>(value: &T) -> Result<String, CanonicalError> {
    // serde_json maps NaN/inf to null; catch them before that, with their path.
    check_finite(value)?;
    let v = serde_json::to_value(value)?;
    let mut out = String::new();
    write_canonical(&v, &mut out);
    Ok(out)
}

fn check_finite<T: Serialize>(value: &T) -> Result<(), CanonicalError> {
    // Round-trip through toml's value model, which keeps NaN and inf, to find them.
    fn walk(v: &toml::Value, path: &mut Vec<String>) -> Result<(), CanonicalError> {
        match v {
            toml::Value::Float(x) if !x.is_finite() => {
                Err(CanonicalError::NonFinite(path.join(".")))
            }
            toml::Value::Table(t) => {
                for (k, v) in t {
                    path.push(k.clone());
                    walk(v, path)?;
                    path.pop();
                }
                Ok(())
            }
            toml::Value::Array(a) => {
                for (i, v) in a.iter().enumerate() {
                    path.push(i.to_string());
                    walk(v, path)?;
                    path.pop();
                }
                Ok(())
            }
            _ => Ok(()),
        }
    }
    // Values toml cannot represent (None fields, ...) are simply not checked here;
    // serde_json below still refuses what JSON cannot hold.
    match toml::Value::try_from(value) {
        Ok(v) => walk(&v, &mut Vec::new()),
        Err(_) => Ok(()),
    }
}

fn write_canonical(v: &Value, out: &mut String) {
    match v {
        Value::Null => out.push_str("null"),
        Value::Bool(b) => out.push_str(if *b { "true" } else { "false" }),
        // serde_json prints u64/i64 exactly and f64 with ryu (shortest round-trip).
        Value::Number(n) => out.push_str(&n.to_string()),
        Value::String(s) => write_string(s, out),
        Value::Array(a) => {
            out.push('[');
            for (i, x) in a.iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_canonical(x, out);
            }
            out.push(']');
        }
        Value::Object(m) => {
            let mut keys: Vec<&String> = m.keys().collect();
            keys.sort();
            out.push('{');
            for (i, k) in keys.into_iter().enumerate() {
                if i > 0 {
                    out.push(',');
                }
                write_string(k, out);
                out.push(':');
                write_canonical(&m[k], out);
            }
            out.push('}');
        }
    }
}

fn write_string(s: &str, out: &mut String) {
    // A string always serialises.
    out.push_str(&serde_json::to_string(s).unwrap_or_default());
}

/// The BLAKE3 hash of a cell's canonical JSON.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct CellHash([u8; 32]);

impl CellHash {
    /// Hashes canonical JSON bytes.
    pub fn of_canonical(canonical: &str) -> CellHash {
        CellHash(*blake3::hash(canonical.as_bytes()).as_bytes())
    }

    /// The full 64-hex-character form.
    pub fn to_hex(&self) -> String {
        blake3::Hash::from_bytes(self.0).to_hex().to_string()
    }

    /// The 12-hex-character prefix shown in listings and used as the cell's directory name.
    pub fn short(&self) -> String {
        let mut s = self.to_hex();
        s.truncate(SHORT_HASH_LEN);
        s
    }

    /// The raw bytes.
    pub fn as_bytes(&self) -> &[u8; 32] {
        &self.0
    }
}

impl fmt::Display for CellHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.to_hex())
    }
}

impl fmt::Debug for CellHash {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "CellHash({})", self.short())
    }
}

impl FromStr for CellHash {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        blake3::Hash::from_hex(s.trim())
            .map(|h| CellHash(*h.as_bytes()))
            .map_err(|e| format!("not a 64-hex-digit cell hash '{s}': {e}"))
    }
}

impl Serialize for CellHash {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.to_hex())
    }
}

impl<'de> Deserialize<'de> for CellHash {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let s = String::deserialize(d)?;
        s.parse().map_err(serde::de::Error::custom)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn keys_sorted_at_every_level_and_no_whitespace() {
        let v = json!({"b": 1, "a": {"z": true, "y": [1, {"d": null, "c": "x"}]}});
        assert_eq!(
            canonical_json(&v).unwrap(),
            r#"{"a":{"y":[1,{"c":"x","d":null}],"z":true},"b":1}"#
        );
    }

    #[test]
    fn floats_print_shortest_roundtrip() {
        let v = json!({"a": 0.995, "b": 1e-12, "c": 1.0, "d": 1e-4, "e": 0.1 + 0.2});
        assert_eq!(
            canonical_json(&v).unwrap(),
            r#"{"a":0.995,"b":1e-12,"c":1.0,"d":0.0001,"e":0.30000000000000004}"#
        );
    }

    #[test]
    fn non_finite_floats_are_refused() {
        #[derive(Serialize)]
        struct S {
            x: f64,
        }
        let e = canonical_json(&S { x: f64::NAN }).unwrap_err();
        assert!(e.to_string().contains("x"), "{e}");
    }

    #[test]
    fn hash_hex_round_trips_and_short_is_a_prefix() {
        let h = CellHash::of_canonical("{}");
        let hex = h.to_hex();
        assert_eq!(hex.len(), 64);
        assert_eq!(h.short(), &hex[..SHORT_HASH_LEN]);
        assert_eq!(hex.parse::<CellHash>().unwrap(), h);
        assert!("xyz".parse::<CellHash>().is_err());
    }
}
