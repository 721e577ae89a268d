//! Per-joint values and the joints a plant declares.

use std::fmt;
use std::ops::{Deref, DerefMut};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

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

/// One value per joint (a position, a speed, a goal, a holding command).
///
/// One joint's value is stored inline (16 bytes, no allocation), so the
/// one-joint plants that dominate the paper's studies pay nothing for the
/// generality; more joints live on the heap. It dereferences to `[f64]`. In
/// recipes a single number stands for a one-joint value, and a list for one
/// value per joint.
#[derive(Clone)]
pub struct Joints(Repr);

#[derive(Clone)]
enum Repr {
    One(f64),
    // A thin pointer keeps `Joints` at 16 bytes (a `Box<[f64]>` would make
    // it 24), so one-joint outcomes stay small to move.
    #[allow(clippy::box_collection)]
    Many(Box<Vec<f64>>),
}

impl Joints {
    /// One joint's value.
    #[inline]
    pub fn one(x: f64) -> Self {
        Joints(Repr::One(x))
    }

    /// `n` zeros.
    pub fn zeros(n: usize) -> Self {
        Joints::from(vec![0.0; n])
    }

    /// A copy of `values`.
    pub fn from_slice(values: &[f64]) -> Self {
        match values {
            [x] => Joints::one(*x),
            _ => Joints(Repr::Many(Box::new(values.to_vec()))),
        }
    }

    /// The values as a slice.
    #[inline]
    pub fn as_slice(&self) -> &[f64] {
        match &self.0 {
            Repr::One(x) => std::slice::from_ref(x),
            Repr::Many(v) => v,
        }
    }

    /// The values as a vector.
    pub fn to_vec(&self) -> Vec<f64> {
        self.as_slice().to_vec()
    }

    /// Appends a value.
    pub fn push(&mut self, x: f64) {
        match &mut self.0 {
            Repr::One(a) => self.0 = Repr::Many(Box::new(vec![*a, x])),
            Repr::Many(v) if v.is_empty() => self.0 = Repr::One(x),
            Repr::Many(v) => v.push(x),
        }
    }

    /// Removes every value.
    pub fn clear(&mut self) {
        self.0 = Repr::Many(Box::default());
    }
}

impl Default for Joints {
    /// No values.
    fn default() -> Self {
        Joints(Repr::Many(Box::default()))
    }
}

impl PartialEq for Joints {
    fn eq(&self, other: &Self) -> bool {
        self.as_slice() == other.as_slice()
    }
}

impl Deref for Joints {
    type Target = [f64];
    #[inline]
    fn deref(&self) -> &[f64] {
        self.as_slice()
    }
}

impl DerefMut for Joints {
    #[inline]
    fn deref_mut(&mut self) -> &mut [f64] {
        match &mut self.0 {
            Repr::One(x) => std::slice::from_mut(x),
            Repr::Many(v) => v,
        }
    }
}

impl fmt::Debug for Joints {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_list().entries(self.as_slice()).finish()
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
        match v.as_slice() {
            [x] => Joints::one(*x),
            _ => Joints(Repr::Many(Box::new(v))),
        }
    }
}

impl<const N: usize> From<[f64; N]> for Joints {
    fn from(v: [f64; N]) -> Self {
        Joints::from_slice(&v)
    }
}

impl FromIterator<f64> for Joints {
    fn from_iter<I: IntoIterator<Item = f64>>(iter: I) -> Self {
        Joints::from(iter.into_iter().collect::<Vec<f64>>())
    }
}

impl Serialize for Joints {
    /// A one-joint value is written as a number, more as a list.
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self.as_slice() {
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
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<Joints, A::Error> {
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

    #[test]
    fn pushing_and_comparing_ignore_the_storage() {
        let mut j = Joints::default();
        assert!(j.is_empty());
        j.push(1.0);
        assert_eq!(j, Joints::one(1.0));
        j.push(2.0);
        j.push(3.0);
        assert_eq!(&*j, &[1.0, 2.0, 3.0]);
        j[1] = 5.0;
        assert_eq!(j, Joints::from(vec![1.0, 5.0, 3.0]));
        assert_eq!(Joints::from(vec![4.0]), Joints::one(4.0));
        assert_eq!(Joints::zeros(2).len(), 2);
        assert_eq!(std::mem::size_of::<Joints>(), 16);
    }
}
