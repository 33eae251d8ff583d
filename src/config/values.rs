//! Small value types shared by the schemas: [`Diag`] (the diagonal of a weight or gain matrix,
//! one number or one per entry, as the dissertation's tables print them) and [`PerJoint`] (one
//! number for every joint, or a `{ joint = value }` table).

use serde::de::{self, MapAccess, SeqAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use std::collections::BTreeMap;
use std::fmt;

/// Diagonal of a weight or gain matrix: one number (the same for every entry) or one number per
/// entry. Diss. Tables 4.7 and 4.9 print diagonal matrices this way.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Diag(pub Vec<f64>);

impl Diag {
    /// The diagonal for an `n`-dimensional objective: a single number repeated, or the listed
    /// numbers if there are `n` of them; `None` for any other length.
    pub fn expand(&self, n: usize) -> Option<Vec<f64>> {
        match self.0.len() {
            1 => Some(vec![self.0[0]; n]),
            len if len == n => Some(self.0.clone()),
            _ => None,
        }
    }
}

impl Serialize for Diag {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [x] => s.serialize_f64(*x),
            v => v.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Diag {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Diag;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or an array of numbers")
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<Diag, E> {
                Ok(Diag(vec![x]))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<Diag, E> {
                Ok(Diag(vec![x as f64]))
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<Diag, E> {
                Ok(Diag(vec![x as f64]))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Diag, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    v.push(x);
                }
                if v.is_empty() {
                    return Err(de::Error::invalid_length(0, &self));
                }
                Ok(Diag(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// A per-joint value: one number for every joint it applies to, or `{ joint = value }`.
#[derive(Debug, Clone, PartialEq)]
pub enum PerJoint {
    /// The same value for every joint.
    All(f64),
    /// A value per named joint (joints not listed get none).
    Each(BTreeMap<String, f64>),
}

impl PerJoint {
    /// The value for `joint`, if any.
    pub fn get(&self, joint: &str) -> Option<f64> {
        match self {
            PerJoint::All(x) => Some(*x),
            PerJoint::Each(m) => m.get(joint).copied(),
        }
    }
}

impl Serialize for PerJoint {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            PerJoint::All(x) => s.serialize_f64(*x),
            PerJoint::Each(m) => {
                let mut map = s.serialize_map(Some(m.len()))?;
                for (k, v) in m {
                    map.serialize_entry(k, v)?;
                }
                map.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = PerJoint;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a number or a table { joint = number }")
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(x))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(x as f64))
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> Result<PerJoint, E> {
                Ok(PerJoint::All(x as f64))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<PerJoint, A::Error> {
                let mut m = BTreeMap::new();
                while let Some((k, v)) = map.next_entry::<String, f64>()? {
                    m.insert(k, v);
                }
                Ok(PerJoint::Each(m))
            }
        }
        d.deserialize_any(V)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Deserialize, Serialize, PartialEq)]
    struct T {
        d: Diag,
        p: PerJoint,
    }

    #[test]
    fn diag_accepts_number_or_array_and_expands() {
        let t: T = toml::from_str("d = 2\np = 1.5\n").expect("parses");
        assert_eq!(t.d, Diag(vec![2.0]));
        assert_eq!(t.d.expand(3), Some(vec![2.0, 2.0, 2.0]));
        assert_eq!(t.p.get("any"), Some(1.5));
        let t: T = toml::from_str("d = [1, 2.5, 3]\np = { a = 1, b = 2.0 }\n").expect("parses");
        assert_eq!(t.d.expand(3), Some(vec![1.0, 2.5, 3.0]));
        assert_eq!(t.d.expand(2), None);
        assert_eq!(t.p.get("b"), Some(2.0));
        assert_eq!(t.p.get("c"), None);
        let back: T = toml::from_str(&toml::to_string(&t).expect("serializes")).expect("parses");
        assert_eq!(back, t);
    }

    #[test]
    fn diag_rejects_strings_and_empty_arrays() {
        assert!(toml::from_str::<T>("d = \"x\"\np = 1\n").is_err());
        assert!(toml::from_str::<T>("d = []\np = 1\n").is_err());
        assert!(toml::from_str::<T>("d = [1, \"x\"]\np = 1\n").is_err());
        assert!(toml::from_str::<T>("d = 1\np = [1]\n").is_err());
    }
}
