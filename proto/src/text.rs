//! Allocation-safe decoding of `String` fields.
//!
//! serde's `String` asks the format for an owned string, and bincode then allocates the whole
//! claimed length before checking that the input holds it: a 20-byte hostile message could
//! make the decoder zero 64 MiB. These functions ask for a *borrowed* `&str` instead, which
//! bincode slices out of the input (failing with `Truncated` if it is not there), and copy
//! only real bytes. Every `String` field carries `#[serde(deserialize_with = "text::string")]`
//! (`Vec<String>`: `text::strings`); the allocation test in `tests/robustness.rs` catches a
//! field that lacks it.

use std::fmt;

use serde::de::{self, Deserialize, Deserializer, SeqAccess, Visitor};

/// Most `String`s preallocated for a `Vec<String>` before any of them is read.
const PREALLOCATED_STRINGS: usize = 1024;

/// Deserializes a `String` from a borrowed `str`, copying only the bytes present.
pub(crate) fn string<'de, D: Deserializer<'de>>(deserializer: D) -> Result<String, D::Error> {
    deserializer.deserialize_str(TextVisitor)
}

/// Deserializes a `Vec<String>` whose elements are read as by [`string`].
pub(crate) fn strings<'de, D: Deserializer<'de>>(deserializer: D) -> Result<Vec<String>, D::Error> {
    deserializer.deserialize_seq(TextsVisitor)
}

struct TextVisitor;

impl Visitor<'_> for TextVisitor {
    type Value = String;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a UTF-8 string")
    }

    fn visit_str<E: de::Error>(self, v: &str) -> Result<String, E> {
        Ok(v.to_owned())
    }

    fn visit_string<E: de::Error>(self, v: String) -> Result<String, E> {
        Ok(v)
    }
}

/// One element of a `Vec<String>`, read through [`string`].
struct Text(String);

impl<'de> Deserialize<'de> for Text {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Text, D::Error> {
        string(deserializer).map(Text)
    }
}

struct TextsVisitor;

impl<'de> Visitor<'de> for TextsVisitor {
    type Value = Vec<String>;

    fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("a sequence of UTF-8 strings")
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<String>, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(PREALLOCATED_STRINGS));
        while let Some(Text(text)) = seq.next_element()? {
            out.push(text);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Texts {
        #[serde(deserialize_with = "super::string")]
        one: String,
        #[serde(deserialize_with = "super::strings")]
        many: Vec<String>,
    }

    fn config() -> impl bincode::config::Config {
        bincode::config::standard()
            .with_fixed_int_encoding()
            .with_little_endian()
    }

    #[test]
    fn strings_round_trip_like_plain_strings() {
        let value = Texts {
            one: "héllo".into(),
            many: vec![String::new(), "x".into()],
        };
        let bytes = bincode::serde::encode_to_vec(&value, config()).unwrap();
        let (back, used): (Texts, usize) = bincode::serde::decode_from_slice(&bytes, config()).unwrap();
        assert_eq!((back, used), (value, bytes.len()));
    }

    #[test]
    fn a_huge_string_length_runs_into_the_end_of_the_input() {
        let mut bytes = (u64::MAX / 2).to_le_bytes().to_vec();
        bytes.extend_from_slice(b"abc");
        let result = bincode::serde::decode_from_slice::<Texts, _>(&bytes, config());
        assert!(
            matches!(result, Err(bincode::error::DecodeError::UnexpectedEnd { .. })),
            "{result:?}"
        );
    }
}
