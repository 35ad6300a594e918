//! A recording's `format` and `version`, read before the whole file is
//! parsed into its types: tells another format, another version and a cut
//! file apart, skipping every other field without building it in memory.

use core::fmt;

use serde::Deserialize;
use serde::de::{self, IgnoredAny, MapAccess, SeqAccess, Visitor};

/// The two fields that say what a file is; every other field is skipped.
#[derive(Debug, Deserialize)]
pub(crate) struct Header {
    /// `format`, when it is a string.
    #[serde(default)]
    pub(crate) format: Scalar,
    /// `version`, when it is a whole number.
    #[serde(default)]
    pub(crate) version: Scalar,
}

/// A field's value when it is a string or a whole number; anything else is
/// skipped (`Other`).
#[derive(Debug, Default, PartialEq, Eq)]
pub(crate) enum Scalar {
    /// The field is absent.
    #[default]
    Missing,
    /// A string.
    Str(String),
    /// A whole number.
    U64(u64),
    /// Another type, skipped.
    Other,
}

impl<'de> Deserialize<'de> for Scalar {
    fn deserialize<D: de::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        d.deserialize_any(ScalarVisitor)
    }
}

struct ScalarVisitor;

impl<'de> Visitor<'de> for ScalarVisitor {
    type Value = Scalar;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Scalar, E> {
        Ok(Scalar::Str(v.chars().take(64).collect()))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scalar, E> {
        Ok(Scalar::U64(v))
    }

    fn visit_i64<E: de::Error>(self, _: i64) -> Result<Scalar, E> {
        Ok(Scalar::Other)
    }

    fn visit_f64<E: de::Error>(self, _: f64) -> Result<Scalar, E> {
        Ok(Scalar::Other)
    }

    fn visit_bool<E: de::Error>(self, _: bool) -> Result<Scalar, E> {
        Ok(Scalar::Other)
    }

    fn visit_unit<E: de::Error>(self) -> Result<Scalar, E> {
        Ok(Scalar::Other)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Scalar, A::Error> {
        while seq.next_element::<IgnoredAny>()?.is_some() {}
        Ok(Scalar::Other)
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Scalar, A::Error> {
        while map.next_entry::<IgnoredAny, IgnoredAny>()?.is_some() {}
        Ok(Scalar::Other)
    }
}
