//! Serde support for const-generic arrays (serde itself covers only fixed lengths up to 32).

use core::fmt;
use core::marker::PhantomData;
use serde::de::{Error, SeqAccess, Visitor};
use serde::ser::SerializeTuple;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Serializes an array as a sequence.
pub fn serialize<S: Serializer, T: Serialize, const L: usize>(
    array: &[T; L],
    serializer: S,
) -> Result<S::Ok, S::Error> {
    let mut seq = serializer.serialize_tuple(L)?;
    for v in array {
        seq.serialize_element(v)?;
    }
    seq.end()
}

/// Deserializes an array from a sequence of exactly `L` elements.
pub fn deserialize<'de, D, T, const L: usize>(deserializer: D) -> Result<[T; L], D::Error>
where
    D: Deserializer<'de>,
    T: Deserialize<'de> + Copy + Default,
{
    struct ArrayVisitor<T, const L: usize>(PhantomData<T>);
    impl<'de, T: Deserialize<'de> + Copy + Default, const L: usize> Visitor<'de>
        for ArrayVisitor<T, L>
    {
        type Value = [T; L];
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            write!(f, "an array of {L} numbers")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[T; L], A::Error> {
            let mut out = [T::default(); L];
            for (i, slot) in out.iter_mut().enumerate() {
                *slot = seq
                    .next_element()?
                    .ok_or_else(|| A::Error::invalid_length(i, &self))?;
            }
            if seq.next_element::<T>()?.is_some() {
                return Err(A::Error::invalid_length(L + 1, &self));
            }
            Ok(out)
        }
    }
    deserializer.deserialize_tuple(L, ArrayVisitor::<T, L>(PhantomData))
}
