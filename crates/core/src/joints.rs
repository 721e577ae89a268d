//! Per-joint values and the joints a plant declares.

use std::fmt;
use std::ops::{Deref, DerefMut};

use serde::{Deserialize, Deserializer, Serialize, Serializer};
use smallvec::SmallVec;

/// One joint of a plant: what its position is called and measured in.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Name used in results and figure titles, e.g. `shoulder`.
    pub name: String,
    /// Unit of the joint's position, e.g. `rad` or `m`.
    pub unit: String,
}

impl Joint {
    /// A joint with this name and position unit.
    pub fn new(name: impl Into<String>, unit: impl Into<String>) -> Self {
        Joint {
            name: name.into(),
            unit: unit.into(),
        }
    }
}

/// One value per joint (a position, a speed, a goal, a holding command),
/// stored inline for up to two joints so one- and two-joint plants never
/// allocate.
///
/// It dereferences to `[f64]`. In recipes a single number stands for a
/// one-joint value, and a list for one value per joint.
#[derive(Clone, PartialEq, Default)]
pub struct Joints(SmallVec<[f64; 2]>);

impl Joints {
    /// One joint's value.
    #[inline]
    pub fn one(x: f64) -> Self {
        let mut v = SmallVec::new();
        v.push(x);
        Joints(v)
    }

    /// `n` zeros.
    pub fn zeros(n: usize) -> Self {
        Joints(SmallVec::from_elem(0.0, n))
    }

    /// A copy of `values`.
    pub fn from_slice(values: &[f64]) -> Self {
        Joints(SmallVec::from_slice(values))
    }

    /// The values as a slice.
    pub fn as_slice(&self) -> &[f64] {
        &self.0
    }

    /// The values as a vector.
    pub fn to_vec(&self) -> Vec<f64> {
        self.0.to_vec()
    }

    /// Appends a value.
    pub fn push(&mut self, x: f64) {
        self.0.push(x);
    }

    /// Removes every value.
    pub fn clear(&mut self) {
        self.0.clear();
    }
}

impl Deref for Joints {
    type Target = [f64];
    #[inline]
    fn deref(&self) -> &[f64] {
        &self.0
    }
}

impl DerefMut for Joints {
    #[inline]
    fn deref_mut(&mut self) -> &mut [f64] {
        &mut self.0
    }
}

impl fmt::Debug for Joints {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.0.iter()).finish()
    }
}

impl From<f64> for Joints {
    fn from(x: f64) -> Self {
        Joints::one(x)
    }
}

impl From<&[f64]> for Joints {
    fn from(v: &[f64]) -> Self {
        Joints::from_slice(v)
    }
}

impl From<Vec<f64>> for Joints {
    fn from(v: Vec<f64>) -> Self {
        Joints(SmallVec::from_vec(v))
    }
}

impl<const N: usize> From<[f64; N]> for Joints {
    fn from(v: [f64; N]) -> Self {
        Joints::from_slice(&v)
    }
}

impl FromIterator<f64> for Joints {
    fn from_iter<I: IntoIterator<Item = f64>>(iter: I) -> Self {
        Joints(iter.into_iter().collect())
    }
}

impl Serialize for Joints {
    /// A one-joint value is written as a number, more as a list.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.0.as_slice() {
            [x] => s.serialize_f64(*x),
            all => all.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for Joints {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = Joints;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number, or a list of numbers with one per joint")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<Joints, E> {
                Ok(Joints::one(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<Joints, E> {
                Ok(Joints::one(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<Joints, E> {
                Ok(Joints::one(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Joints, A::Error> {
                let mut out = Joints::default();
                while let Some(x) = seq.next_element::<f64>()? {
                    out.push(x);
                }
                Ok(out)
            }
        }
        d.deserialize_any(Visit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_number_is_one_joint_and_a_list_is_many() {
        let one: Joints = serde_json::from_str("1.5").unwrap();
        assert_eq!(&*one, &[1.5]);
        let two: Joints = serde_json::from_str("[1, 0.5]").unwrap();
        assert_eq!(&*two, &[1.0, 0.5]);
        assert_eq!(serde_json::to_string(&one).unwrap(), "1.5");
        assert_eq!(serde_json::to_string(&two).unwrap(), "[1.0,0.5]");
        assert!(serde_json::from_str::<Joints>("\"x\"").is_err());
    }
}
