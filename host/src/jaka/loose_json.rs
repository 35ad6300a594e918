//! JSON read without allocating, for the messages the servo stream reads on
//! every step (the `servo_j` reply, the status message): a field's value is
//! borrowed from the bytes as a [`Loose`] (a number as serde_json's own
//! `u64` / `i64` / `f64`, a string, a boolean, an array of up to six
//! numbers), so the readers apply the same rules as over a
//! [`serde_json::Value`] (`as_u64`, `as_i64`, `as_f64`, `as_str`) with no
//! heap. Only a string with escapes (`\"`, `\u..`) is copied, and only an
//! array longer than six is skipped whole rather than kept.

use std::borrow::Cow;

use serde::de::{self, Deserializer, IgnoredAny, SeqAccess, Visitor};
use twinarm_shared::JOINT_COUNT;

/// One JSON value, read loosely: what the message readers look at, borrowed.
#[derive(Clone, Debug, PartialEq)]
pub enum Loose<'a> {
    /// `true` / `false`.
    Bool(bool),
    /// A non-negative integer.
    U64(u64),
    /// A negative integer.
    I64(i64),
    /// A number with a fraction or an exponent.
    F64(f64),
    /// A string.
    Str(Cow<'a, str>),
    /// An array of numbers: the first six (as `f64`), and how many there were
    /// (`None`: an element was not a number).
    Numbers([f64; JOINT_COUNT], Option<usize>),
    /// `null`, an object, or an array of something else.
    Other,
}

impl Loose<'_> {
    /// As `serde_json::Value::as_u64`.
    pub fn as_u64(&self) -> Option<u64> {
        match self {
            Self::U64(v) => Some(*v),
            _ => None,
        }
    }

    /// As `serde_json::Value::as_i64`.
    pub fn as_i64(&self) -> Option<i64> {
        match self {
            Self::U64(v) => i64::try_from(*v).ok(),
            Self::I64(v) => Some(*v),
            _ => None,
        }
    }

    /// As `serde_json::Value::as_f64`.
    pub fn as_f64(&self) -> Option<f64> {
        match self {
            Self::U64(v) => Some(*v as f64),
            Self::I64(v) => Some(*v as f64),
            Self::F64(v) => Some(*v),
            _ => None,
        }
    }

    /// As `serde_json::Value::as_str`.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Self::Str(s) => Some(s),
            _ => None,
        }
    }

    /// Six joint angles, each finite also as the `f32` radians it becomes
    /// (the rule of `protocol::six`).
    pub fn six(&self) -> Option<[f64; JOINT_COUNT]> {
        match self {
            Self::Numbers(v, Some(JOINT_COUNT))
                if v.iter().all(|f| f.is_finite() && (f.to_radians() as f32).is_finite()) =>
            {
                Some(*v)
            }
            _ => None,
        }
    }
}

/// A number, or not (an array's element).
struct Element(Option<f64>);

impl<'de> de::Deserialize<'de> for Element {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        match d.deserialize_any(LooseVisitor)? {
            Loose::U64(v) => Ok(Self(Some(v as f64))),
            Loose::I64(v) => Ok(Self(Some(v as f64))),
            Loose::F64(v) => Ok(Self(Some(v))),
            _ => Ok(Self(None)),
        }
    }
}

struct LooseVisitor;

impl<'de> Visitor<'de> for LooseVisitor {
    type Value = Loose<'de>;

    fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Self::Value, E> {
        Ok(Loose::Bool(v))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Self::Value, E> {
        Ok(Loose::U64(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Self::Value, E> {
        // serde_json hands non-negative integers to visit_u64; kept apart all the same
        Ok(u64::try_from(v).map_or(Loose::I64(v), Loose::U64))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Self::Value, E> {
        Ok(Loose::F64(v))
    }

    fn visit_borrowed_str<E: de::Error>(self, v: &'de str) -> Result<Self::Value, E> {
        Ok(Loose::Str(Cow::Borrowed(v)))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Self::Value, E> {
        Ok(Loose::Str(Cow::Owned(v.to_owned())))
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<Self::Value, E> {
        Ok(Loose::Str(Cow::Owned(v)))
    }

    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(Loose::Other)
    }

    fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
        Ok(Loose::Other)
    }

    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        d.deserialize_any(self)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        let mut out = [0.0; JOINT_COUNT];
        let mut n = 0_usize;
        let mut numbers = true;
        while n < JOINT_COUNT {
            match seq.next_element::<Element>()? {
                Some(Element(Some(v))) => out[n] = v,
                Some(Element(None)) => numbers = false,
                None => return Ok(Loose::Numbers(out, numbers.then_some(n))),
            }
            n += 1;
        }
        // a longer array: the rest is skipped, counted
        while seq.next_element::<IgnoredAny>()?.is_some() {
            n += 1;
        }
        Ok(Loose::Numbers(out, numbers.then_some(n)))
    }

    fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
        while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
        Ok(Loose::Other)
    }
}

impl<'de> de::Deserialize<'de> for Loose<'de> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(LooseVisitor)
    }
}

/// Reads the JSON object `bytes`, calling `on` with each key and its value
/// (keys with escapes are copied); an error when `bytes` is not one JSON object.
pub fn for_each_field<'a>(bytes: &'a [u8], mut on: impl FnMut(&str, Loose<'a>)) -> Result<(), serde_json::Error> {
    struct Fields<'f, F>(&'f mut F);

    impl<'de, F: FnMut(&str, Loose<'de>)> Visitor<'de> for Fields<'_, F> {
        type Value = ();

        fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            f.write_str("a JSON object")
        }

        fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
            while let Some(key) = map.next_key::<Loose<'de>>()? {
                let value = map.next_value::<Loose<'de>>()?;
                (self.0)(key.as_str().unwrap_or(""), value);
            }
            Ok(())
        }
    }

    let mut d = serde_json::Deserializer::from_slice(bytes);
    d.deserialize_map(Fields(&mut on))?;
    d.end()
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use proptest::prelude::*;
    use serde_json::Value;

    fn field<'a>(bytes: &'a [u8], name: &str) -> Option<Loose<'a>> {
        let mut out = None;
        for_each_field(bytes, |k, v| {
            if k == name {
                out = Some(v);
            }
        })
        .unwrap();
        out
    }

    #[test]
    fn values_read_as_serde_json_reads_them() {
        let bytes =
            br#"{"a":3,"b":-4,"c":2.5,"d":"x\"y","e":true,"f":[1,2,3,4,5,6],"g":{"h":[1]},"i":null,"j":[1,"x"]}"#;
        assert_eq!(field(bytes, "a").unwrap().as_u64(), Some(3));
        assert_eq!(field(bytes, "b").unwrap().as_i64(), Some(-4));
        assert_eq!(field(bytes, "b").unwrap().as_u64(), None);
        assert_eq!(field(bytes, "c").unwrap().as_f64(), Some(2.5));
        assert_eq!(field(bytes, "c").unwrap().as_i64(), None);
        assert_eq!(field(bytes, "d").unwrap().as_str(), Some("x\"y"));
        assert_eq!(field(bytes, "e").unwrap(), Loose::Bool(true));
        assert_eq!(field(bytes, "f").unwrap().six(), Some([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]));
        assert_eq!(field(bytes, "g").unwrap(), Loose::Other);
        assert_eq!(field(bytes, "i").unwrap(), Loose::Other);
        assert_eq!(field(bytes, "j").unwrap().six(), None);
        assert!(for_each_field(b"[1]", |_, _| {}).is_err());
        assert!(for_each_field(b"{\"a\":1} x", |_, _| {}).is_err());
        assert!(for_each_field(b"{\"a\":", |_, _| {}).is_err());
    }

    fn json_value() -> impl Strategy<Value = Value> {
        let leaf = prop_oneof![
            Just(Value::Null),
            any::<bool>().prop_map(Value::from),
            any::<i64>().prop_map(Value::from),
            any::<u64>().prop_map(Value::from),
            (-1e6f64..1e6).prop_map(Value::from),
            "[a-z\"\\\\]{0,6}".prop_map(Value::from),
        ];
        leaf.prop_recursive(2, 12, 8, |inner| {
            prop_oneof![
                proptest::collection::vec(inner.clone(), 0..8).prop_map(Value::from),
                proptest::collection::btree_map("[a-z]{1,3}", inner, 0..3)
                    .prop_map(|m| Value::Object(m.into_iter().collect())),
            ]
        })
    }

    proptest! {
        #[test]
        fn every_field_reads_as_the_value_reads(fields in proptest::collection::btree_map("[a-z]{1,4}", json_value(), 0..6)) {
            let object: serde_json::Map<String, Value> = fields.into_iter().collect();
            let bytes = serde_json::to_vec(&Value::Object(object)).unwrap();
            // the reference reads the same bytes (serde_json's float parsing is not an exact round trip)
            let Value::Object(object) = serde_json::from_slice::<Value>(&bytes).unwrap() else {
                unreachable!("an object")
            };
            let mut seen = 0;
            for_each_field(&bytes, |k, v| {
                seen += 1;
                let reference = &object[k];
                assert_eq!(v.as_u64(), reference.as_u64(), "{k}");
                assert_eq!(v.as_i64(), reference.as_i64(), "{k}");
                assert_eq!(v.as_f64(), reference.as_f64(), "{k}");
                assert_eq!(v.as_str(), reference.as_str(), "{k}");
                assert_eq!(v.six(), super::super::protocol::six(reference), "{k}");
                assert_eq!(matches!(v, Loose::Bool(_)), reference.is_boolean(), "{k}");
            }).unwrap();
            prop_assert_eq!(seen, object.len());
        }
    }
}
