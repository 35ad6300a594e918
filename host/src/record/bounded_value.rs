//! A free-form JSON field (a recording's experiment summary) read with a
//! bound on its number of values: a `serde_json::Value` takes tens of bytes
//! per value, so an array of a hundred million zeros in a file would take
//! gigabytes. Past the bound the recording is refused.

use core::cell::Cell;
use core::fmt;

use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};
use serde_json::{Map, Number, Value};

/// Most JSON values (numbers, strings, arrays, objects, ...) in the field;
/// an experiment's summary has a few hundred.
pub(crate) const MAX_VALUES: usize = 200_000;

/// `deserialize_with` for an `Option<Value>` field.
pub(crate) fn option<'de, D: Deserializer<'de>>(d: D) -> Result<Option<Value>, D::Error> {
    let budget = Cell::new(MAX_VALUES);
    let v = Node { budget: &budget }.deserialize(d)?;
    Ok(if v.is_null() { None } else { Some(v) })
}

#[derive(Clone, Copy)]
struct Node<'a> {
    budget: &'a Cell<usize>,
}

impl Node<'_> {
    fn take<E: de::Error>(self) -> Result<(), E> {
        match self.budget.get() {
            0 => Err(E::custom(format_args!(
                "more than {MAX_VALUES} values in a free-form field"
            ))),
            n => {
                self.budget.set(n - 1);
                Ok(())
            }
        }
    }
}

impl<'de> DeserializeSeed<'de> for Node<'_> {
    type Value = Value;

    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Node<'_> {
    type Value = Value;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a JSON value")
    }

    fn visit_bool<E: de::Error>(self, v: bool) -> Result<Value, E> {
        self.take()?;
        Ok(Value::Bool(v))
    }

    fn visit_i64<E: de::Error>(self, v: i64) -> Result<Value, E> {
        self.take()?;
        Ok(Value::Number(v.into()))
    }

    fn visit_u64<E: de::Error>(self, v: u64) -> Result<Value, E> {
        self.take()?;
        Ok(Value::Number(v.into()))
    }

    fn visit_f64<E: de::Error>(self, v: f64) -> Result<Value, E> {
        self.take()?;
        Ok(Number::from_f64(v).map_or(Value::Null, Value::Number))
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<Value, E> {
        self.take()?;
        Ok(Value::String(v.to_owned()))
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<Value, E> {
        self.take()?;
        Ok(Value::String(v))
    }

    fn visit_unit<E: de::Error>(self) -> Result<Value, E> {
        self.take()?;
        Ok(Value::Null)
    }

    fn visit_none<E: de::Error>(self) -> Result<Value, E> {
        self.visit_unit()
    }

    fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<Value, D::Error> {
        self.deserialize(d)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Value, A::Error> {
        self.take()?;
        let mut out = Vec::new();
        while let Some(v) = seq.next_element_seed(self)? {
            out.push(v);
        }
        Ok(Value::Array(out))
    }

    fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Value, A::Error> {
        self.take()?;
        let mut out = Map::new();
        while let Some(k) = map.next_key::<String>()? {
            self.take()?;
            let v = map.next_value_seed(self)?;
            out.insert(k, v);
        }
        Ok(Value::Object(out))
    }
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;

    #[derive(serde::Deserialize)]
    struct Holder {
        #[serde(default, deserialize_with = "option")]
        summary: Option<Value>,
    }

    #[test]
    fn a_summary_reads_back_as_json_and_a_huge_one_is_refused() {
        let h: Holder = serde_json::from_str(r#"{"summary": {"a": [1, 2.5, "x", null, true]}}"#).unwrap();
        assert_eq!(h.summary.unwrap(), serde_json::json!({"a": [1, 2.5, "x", null, true]}));
        let h: Holder = serde_json::from_str(r#"{"summary": null}"#).unwrap();
        assert!(h.summary.is_none());
        let huge = format!("{{\"summary\": [{}0]}}", "0,".repeat(MAX_VALUES));
        let e = serde_json::from_str::<Holder>(&huge).err().unwrap().to_string();
        assert!(e.contains("more than 200000 values"), "{e}");
    }
}
