//! What typetag's registry knows about a role, read back without a hand-written table: the
//! registered names (from typetag's own "unknown variant" answer) and, per name, a sample spec
//! object and the serde field names of its struct (a deserializer that answers every request
//! with a neutral value — 0, "", an empty list, `None` — and records the `fields` that serde's
//! derive hands to `deserialize_struct`). The sample is never built into a runtime object: it
//! exists to ask the spec for its documentation ([`super::registry::SpecDoc`]).

use std::cell::RefCell;
use std::fmt;

use serde::de::{self, DeserializeOwned, DeserializeSeed, IntoDeserializer, Visitor};

/// The error of the probing deserializers.
#[derive(Debug)]
pub struct ProbeError(pub String);

impl fmt::Display for ProbeError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for ProbeError {}
impl de::Error for ProbeError {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self(msg.to_string())
    }
}

/// A name no spec can be registered under (typetag then lists the registered ones).
const NO_SUCH_TYPE: &str = "\u{1}kle3-probe";

/// The names registered with typetag for the role whose trait object is `T`, sorted.
pub fn names<T: ?Sized>() -> Vec<String>
where
    Box<T>: DeserializeOwned,
{
    let fields = RefCell::new(None);
    match <Box<T> as serde::Deserialize>::deserialize(Tagged {
        name: NO_SUCH_TYPE,
        fields: &fields,
    }) {
        Ok(_) => Vec::new(),
        Err(ProbeError(message)) => parse_expected(&message),
    }
}

/// serde's "unknown variant `x`, expected one of `a`, `b`" (or "expected `a`", "expected `a` or
/// `b`", "there are no variants"): the expected names.
fn parse_expected(message: &str) -> Vec<String> {
    let Some(pos) = message.find("expected") else {
        return Vec::new();
    };
    let mut names: Vec<String> = message[pos..]
        .split('`')
        .skip(1)
        .step_by(2)
        .map(str::to_string)
        .collect();
    names.sort();
    names
}

/// A sample spec of the registered type `name` and the serde names of its fields, in
/// declaration order.
pub fn sample<T: ?Sized>(name: &str) -> Result<(Box<T>, Vec<&'static str>), String>
where
    Box<T>: DeserializeOwned,
{
    let fields = RefCell::new(None);
    let spec = <Box<T> as serde::Deserialize>::deserialize(Tagged {
        name,
        fields: &fields,
    })
    .map_err(|e| e.0)?;
    let fields = fields.into_inner().unwrap_or(&[]);
    Ok((spec, fields.to_vec()))
}

/// `{ name: <sample> }`: an externally tagged value, as typetag reads it.
struct Tagged<'a> {
    name: &'a str,
    fields: &'a RefCell<Option<&'static [&'static str]>>,
}

impl<'de> de::Deserializer<'de> for Tagged<'_> {
    type Error = ProbeError;
    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_map(OneEntry {
            key: Some(self.name),
            fields: self.fields,
        })
    }
    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string bytes byte_buf
        option unit unit_struct newtype_struct seq tuple tuple_struct map struct enum identifier
        ignored_any
    }
}

struct OneEntry<'a> {
    key: Option<&'a str>,
    fields: &'a RefCell<Option<&'static [&'static str]>>,
}

impl<'de> de::MapAccess<'de> for OneEntry<'_> {
    type Error = ProbeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, ProbeError> {
        match self.key.take() {
            None => Ok(None),
            Some(k) => seed.deserialize(k.into_deserializer()).map(Some),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, ProbeError> {
        seed.deserialize(Sample {
            fields: self.fields,
        })
    }
}

/// Answers every request with a neutral value; records the first struct's field names.
#[derive(Clone, Copy)]
struct Sample<'a> {
    fields: &'a RefCell<Option<&'static [&'static str]>>,
}

impl<'de> de::Deserializer<'de> for Sample<'_> {
    type Error = ProbeError;
    fn deserialize_any<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_unit()
    }
    fn deserialize_bool<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_bool(false)
    }
    fn deserialize_i64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_i64(0)
    }
    fn deserialize_u64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_u64(0)
    }
    fn deserialize_f64<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_f64(0.0)
    }
    fn deserialize_str<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_str("")
    }
    fn deserialize_option<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_none()
    }
    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        visitor: V,
    ) -> Result<V::Value, ProbeError> {
        visitor.visit_newtype_struct(self)
    }
    fn deserialize_seq<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_seq(Items {
            left: 0,
            sample: self,
        })
    }
    fn deserialize_tuple<V: Visitor<'de>>(
        self,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, ProbeError> {
        visitor.visit_seq(Items {
            left: len,
            sample: self,
        })
    }
    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        len: usize,
        visitor: V,
    ) -> Result<V::Value, ProbeError> {
        self.deserialize_tuple(len, visitor)
    }
    fn deserialize_map<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_map(Fields {
            names: &[],
            next: 0,
            sample: self,
        })
    }
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _: &'static str,
        fields: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, ProbeError> {
        self.fields.borrow_mut().get_or_insert(fields);
        visitor.visit_map(Fields {
            names: fields,
            next: 0,
            sample: self,
        })
    }
    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _: &'static str,
        variants: &'static [&'static str],
        visitor: V,
    ) -> Result<V::Value, ProbeError> {
        let first = variants
            .first()
            .ok_or_else(|| ProbeError("an enum without variants".into()))?;
        visitor.visit_enum(first.into_deserializer())
    }
    fn deserialize_string<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_str("")
    }
    fn deserialize_char<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_char('a')
    }
    fn deserialize_bytes<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_bytes(&[])
    }
    fn deserialize_byte_buf<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_bytes(&[])
    }
    fn deserialize_identifier<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
        visitor.visit_str("")
    }
    small_numbers! {
        deserialize_i8 deserialize_i16 deserialize_i32 deserialize_i128 => visit_i64(0),
        deserialize_u8 deserialize_u16 deserialize_u32 deserialize_u128 => visit_u64(0),
        deserialize_f32 => visit_f64(0.0),
    }
    serde::forward_to_deserialize_any! { unit unit_struct ignored_any }
}

/// The narrower number requests answered like their 64-bit forms.
macro_rules! small_numbers {
    ($($($method:ident)+ => $visit:ident($zero:expr)),+ $(,)?) => {
        $($(
            fn $method<V: Visitor<'de>>(self, visitor: V) -> Result<V::Value, ProbeError> {
                visitor.$visit($zero)
            }
        )+)+
    };
}
use small_numbers;

struct Items<'a> {
    left: usize,
    sample: Sample<'a>,
}

impl<'de> de::SeqAccess<'de> for Items<'_> {
    type Error = ProbeError;
    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, ProbeError> {
        if self.left == 0 {
            return Ok(None);
        }
        self.left -= 1;
        seed.deserialize(self.sample).map(Some)
    }
}

struct Fields<'a> {
    names: &'static [&'static str],
    next: usize,
    sample: Sample<'a>,
}

impl<'de> de::MapAccess<'de> for Fields<'_> {
    type Error = ProbeError;
    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, ProbeError> {
        let Some(name) = self.names.get(self.next) else {
            return Ok(None);
        };
        self.next += 1;
        seed.deserialize((*name).into_deserializer()).map(Some)
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(
        &mut self,
        seed: V,
    ) -> Result<V::Value, ProbeError> {
        seed.deserialize(self.sample)
    }
}
