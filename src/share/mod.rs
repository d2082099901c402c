//! Sharing codecs: weight presets and whole setups in a URL fragment ([`fragment`]), the
//! project file ([`project`]), and CSV exports ([`csv`]). Everything decoded here is untrusted
//! input (a link or a file from anyone), so decoding is strict, size-capped and never panics;
//! every failure is an [`InputError`] that names the field and says what is allowed.
//!
//! # Fragment grammar
//!
//! ```text
//! fragment = [ "#" ] [ entry *( "&" entry ) ]        ; at most MAX_FRAGMENT_BYTES bytes
//! entry    = key "=" value                           ; each key at most once
//! key      = "w" / "e" / "s"                         ; any other key is an error
//! w-value  = weight 4( "," weight )                  ; PI1..PI5
//! e-value  = row *( ";" row )                        ; 1 to MAX_EXPERTS rows
//! row      = weight 4( "," weight )
//! weight   = [ "-" ] 1*DIGIT [ "." 1*DIGIT ] [ ( "e" / "E" ) [ "+" / "-" ] 1*DIGIT ]
//!            ; at most 32 characters and 17 significant digits; its value is 0 or lies
//!            ; in [LINK_WEIGHT_MIN, LINK_WEIGHT_MAX] = [1e-6, 1e6] ("-" only on a zero,
//!            ; which keeps its sign bit); the five of w, or the whole table, not all 0
//! s-value  = version "." payload                     ; version is the share format, 1
//! payload  = base64url, no padding, of raw DEFLATE of the compact JSON of a Setup
//! ```
//!
//! Keys and values may be percent-encoded (`%2C` for `,`), as some mail and chat programs
//! rewrite links; a broken percent escape is an error.
//!
//! Encoders write weights with Rust's shortest round-trip formatting (`{}`), and the decoder
//! parses them with `str::parse::<f64>`, so a weight comes back with the same bits. The JSON
//! inside `s=` and the project file is read by `serde_json` with its `float_roundtrip`
//! feature (Cargo.toml), whose float parser is correctly rounded: a number serde_json wrote
//! reads back with the same bits, so a shared link reproduces the sharer's numbers exactly.
//!
//! # Caps
//!
//! - the fragment: [`MAX_FRAGMENT_BYTES`] (16 KiB);
//! - the inflated JSON of a shared setup: [`MAX_SETUP_JSON_BYTES`] (256 KiB), enforced while
//!   inflating, so a deflate bomb costs at most that much memory;
//! - a project file: [`MAX_PROJECT_BYTES`] (32 MiB);
//! - JSON nesting: [`MAX_JSON_DEPTH`] levels (a project file with a report needs under 10),
//!   and at most [`MAX_JSON_VALUES`] values in one document.
//!
//! Every size cap is checked before any parsing; depth and value count are checked by a first
//! pass over the text that allocates nothing, before any typed value is built.
//!
//! # Strictness
//!
//! The JSON must deserialize into [`Setup`] and then pass [`Setup::validate`]. The schema
//! structs carry `deny_unknown_fields`, and the reader refuses any key that a type would
//! otherwise skip (the report types), an array where a struct goes (serde would read the
//! struct's fields by position), and `2.0` where an integer goes. Arrays have exact lengths.
//! Fields that the schema gives defaults for (`#[serde(default)]`) may be missing, as in any
//! saved setup. Field paths come from `serde_path_to_error` (list positions counted from 1,
//! as in `Setup::validate`). Input echoed into a message is cut to 40 characters and every
//! character outside a plain set (letters, digits, a few punctuation marks) is written as
//! `\u{..}`, so no `<`, `>`, `&` or quote from the input ever reaches a message.
//!
//! Raw DEFLATE carries no checksum: a link whose bytes were altered either fails to decode or
//! decodes to some other setup, which is then held to exactly the same rules as any other.

pub mod csv;
pub mod fragment;
pub mod project;

pub use csv::{front_csv, sweep_csv, table3_csv};
pub use fragment::{
    decode_fragment, encode_expert_table, encode_fragment, encode_setup, encode_weights, Fragment,
    LINK_WEIGHT_MAX, LINK_WEIGHT_MIN, MAX_FRAGMENT_BYTES, MAX_WEIGHT_CHARS, MAX_WEIGHT_DIGITS,
};
pub use project::{
    decode_project, encode_project, MAX_PROJECT_BYTES, PROJECT_FORMAT, PROJECT_SCHEMA,
};

use crate::error::InputError;
use crate::setup::Setup;
use serde::de::{self, DeserializeOwned, DeserializeSeed, Visitor};
use serde_path_to_error::Segment;
use std::fmt::{self, Write as _};

/// Version of the `s=` format (the number before the dot).
pub const SHARE_VERSION: u32 = 1;
/// Largest inflated JSON of a shared setup (bytes).
pub const MAX_SETUP_JSON_BYTES: usize = 256 * 1024;
/// Deepest JSON nesting accepted.
pub const MAX_JSON_DEPTH: usize = 64;
/// Most JSON values (numbers, strings, lists, …) in one document: bounds the memory a
/// project file can take (a pretty-printed file needs well over 8 bytes per value, so no file
/// under the size cap that this build wrote comes near it).
pub const MAX_JSON_VALUES: usize = 4_000_000;
/// Most characters of input echoed into an error message.
pub(crate) const MAX_ECHO_CHARS: usize = 40;

/// Reads a setup from JSON text as strictly as a link does (exact lengths, no unknown keys,
/// integers where integers go, exact floats), then validates it. Field names are those of
/// `Setup::validate` (`vehicle.wheels[3].mass_kg`), so the page can show them beside inputs.
/// The wasm bindings read every setup the page hands them through this function.
pub fn decode_setup_json(text: &str) -> Result<Setup, InputError> {
    if text.len() > MAX_SETUP_JSON_BYTES {
        return Err(InputError::new(
            "setup",
            format!("the setup is larger than the limit of {MAX_SETUP_JSON_BYTES} bytes"),
        ));
    }
    check_syntax(text).map_err(|e| {
        InputError::new(
            "setup",
            format!("not valid JSON: {} at byte {}", e.what, e.byte(text)),
        )
    })?;
    let setup: Setup = read_typed(text, "setup", false).map_err(|e| {
        let field = match e.field.strip_prefix("setup.") {
            Some(rest) => rest.to_string(),
            None => e.field,
        };
        InputError::new(field, e.message)
    })?;
    setup.validate()?;
    Ok(setup)
}

/// Reads any `T` from JSON text as strictly as [`decode_setup_json`] reads a setup (exact
/// floats, no unknown keys, integers where integers go), naming problems by their path under
/// `root` (a plain name such as `duty`). For small side files such as a CLI's duty cycle; it
/// does not validate beyond the types.
pub fn decode_json_strict<T: DeserializeOwned>(text: &str, root: &str) -> Result<T, InputError> {
    if text.len() > MAX_SETUP_JSON_BYTES {
        return Err(InputError::new(
            root,
            format!("the file is larger than the limit of {MAX_SETUP_JSON_BYTES} bytes"),
        ));
    }
    check_syntax(text).map_err(|e| {
        InputError::new(
            root,
            format!("not valid JSON: {} at byte {}", e.what, e.byte(text)),
        )
    })?;
    read_typed(text, root, false)
}

// ---------------------------------------------------------------------------------------
// First pass: well-formed JSON within the depth and value caps

/// Where and why a text is not JSON this module reads.
struct Syntax {
    what: String,
    line: usize,
    column: usize,
    /// The text ended inside a value.
    eof: bool,
}

impl Syntax {
    /// Byte offset of the position, from serde_json's line and (byte) column.
    fn byte(&self, text: &str) -> usize {
        let line_start: usize = text
            .split_inclusive('\n')
            .take(self.line.saturating_sub(1))
            .map(str::len)
            .sum();
        (line_start + self.column.saturating_sub(1)).min(text.len())
    }
}

/// Parses `text` without building anything, refusing bad syntax, nesting deeper than
/// [`MAX_JSON_DEPTH`] and more than [`MAX_JSON_VALUES`] values.
fn check_syntax(text: &str) -> Result<(), Syntax> {
    let mut de = serde_json::Deserializer::from_str(text);
    let mut values = 0;
    Census {
        depth: 0,
        values: &mut values,
    }
    .deserialize(&mut de)
    .and_then(|()| de.end())
    .map_err(|e| Syntax {
        what: syntax_words(&without_position(&e)),
        line: e.line(),
        column: e.column().max(1),
        eof: e.is_eof(),
    })
}

const TOO_DEEP: &str = "the nesting is too deep";

/// Visits every value once, counting them and tracking the depth. Strings are visited
/// (not skipped), so serde_json checks their escapes.
struct Census<'a> {
    depth: usize,
    values: &'a mut usize,
}

impl<'de> DeserializeSeed<'de> for Census<'_> {
    type Value = ();

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<(), D::Error> {
        *self.values += 1;
        if *self.values > MAX_JSON_VALUES {
            return Err(de::Error::custom(format!(
                "there are too many values (more than {MAX_JSON_VALUES})"
            )));
        }
        if self.depth > MAX_JSON_DEPTH {
            return Err(de::Error::custom(TOO_DEEP));
        }
        d.deserialize_any(self)
    }
}

impl<'de> Visitor<'de> for Census<'_> {
    type Value = ();

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.write_str("any JSON value")
    }

    fn visit_bool<E>(self, _: bool) -> Result<(), E> {
        Ok(())
    }
    fn visit_i64<E>(self, _: i64) -> Result<(), E> {
        Ok(())
    }
    fn visit_u64<E>(self, _: u64) -> Result<(), E> {
        Ok(())
    }
    fn visit_f64<E>(self, _: f64) -> Result<(), E> {
        Ok(())
    }
    fn visit_str<E>(self, _: &str) -> Result<(), E> {
        Ok(())
    }
    fn visit_unit<E>(self) -> Result<(), E> {
        Ok(())
    }

    fn visit_seq<A: de::SeqAccess<'de>>(self, mut seq: A) -> Result<(), A::Error> {
        while seq
            .next_element_seed(Census {
                depth: self.depth + 1,
                values: &mut *self.values,
            })?
            .is_some()
        {}
        Ok(())
    }

    fn visit_map<A: de::MapAccess<'de>>(self, mut map: A) -> Result<(), A::Error> {
        while map.next_key::<String>()?.is_some() {
            map.next_value_seed(Census {
                depth: self.depth + 1,
                values: &mut *self.values,
            })?;
        }
        Ok(())
    }
}

/// serde_json's message without its " at line L column C".
fn without_position(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let tail = format!(" at line {} column {}", e.line(), e.column());
    text.strip_suffix(&tail).unwrap_or(&text).to_string()
}

/// serde_json's syntax messages in the words the page shows.
fn syntax_words(msg: &str) -> String {
    const WORDS: &[(&str, &str)] = &[
        ("EOF while parsing", "the text ends too early"),
        ("trailing characters", "unexpected text after the end"),
        ("trailing comma", "a comma before a closing bracket"),
        ("number out of range", "a number is too large"),
        ("expected value", "unexpected character"),
        ("expected ident", "unexpected word"),
        ("invalid number", "a number is malformed"),
        ("key must be a string", "expected a key in double quotes"),
        ("expected `:`", "expected : after a key"),
        ("expected `,` or `]`", "expected , or ] in a list"),
        ("expected `,` or `}`", "expected , or } in an object"),
        ("control character", "a control character in a string"),
        ("lone leading surrogate", "a \\u surrogate is not paired"),
        (
            "invalid unicode code point",
            "a \\u surrogate is not paired",
        ),
        (
            "unexpected end of hex escape",
            "a \\u escape is cut short or its surrogate is not paired",
        ),
        ("invalid escape", "unknown escape in a string"),
        ("recursion limit exceeded", TOO_DEEP),
    ];
    WORDS
        .iter()
        .find(|(serde_says, _)| msg.starts_with(serde_says))
        .map_or_else(|| sanitize(msg), |(_, we_say)| we_say.to_string())
}

// ---------------------------------------------------------------------------------------
// Second pass: typed, strict, with field paths

/// Reads `T` from text that passed [`check_syntax`], naming any problem by its path under
/// `root` (`setup.vehicle.wheels[3].mass_kg`). With `null_is_nan`, `null` where a float goes
/// reads as NaN (how serde_json writes a report's NaN and infinities).
fn read_typed<T: DeserializeOwned>(
    text: &str,
    root: &str,
    null_is_nan: bool,
) -> Result<T, InputError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let strict = Strict {
        de: &mut de,
        null_is_nan,
    };
    let value: T = serde_path_to_error::deserialize(strict).map_err(|e| {
        let mut field = root.to_string();
        for seg in e.path() {
            match seg {
                Segment::Seq { index } => {
                    let _ = write!(field, "[{}]", index + 1);
                }
                Segment::Map { key } => {
                    field.push('.');
                    field.push_str(&key_name(key));
                }
                Segment::Enum { .. } | Segment::Unknown => {}
            }
        }
        let (tail, message) = data_words(&without_position(e.inner()));
        // An unknown key is already the last step of the path; a missing or repeated one is not.
        let last_key = match e.path().iter().next_back() {
            Some(Segment::Map { key }) => Some(key.as_str()),
            _ => None,
        };
        if let Some(t) = tail.filter(|t| Some(t.as_str()) != last_key) {
            field.push('.');
            field.push_str(&key_name(&t));
        }
        InputError::new(field, message)
    })?;
    de.end()
        .map_err(|_| InputError::new(root, "unexpected text after the end"))?;
    Ok(value)
}

const UNKNOWN_FIELD: &str = "is not a known field here";

/// serde_json over the text, with the three rules serde leaves open: a struct must be an
/// object, a key the type would skip is an error, and (in reports) `null` is NaN.
/// Every nested value is read through the same wrapper.
struct Strict<D> {
    de: D,
    null_is_nan: bool,
}

impl<D> Strict<D> {
    fn wrap<V>(&self, v: V) -> Wrap<V> {
        Wrap {
            v,
            null_is_nan: self.null_is_nan,
            unit_is_nan: false,
        }
    }
}

macro_rules! forward {
    ($($method:ident)*) => {$(
        fn $method<V: Visitor<'de>>(self, v: V) -> Result<V::Value, D::Error> {
            let w = self.wrap(v);
            self.de.$method(w)
        }
    )*};
}

impl<'de, D: de::Deserializer<'de>> de::Deserializer<'de> for Strict<D> {
    type Error = D::Error;

    forward! {
        deserialize_any deserialize_bool deserialize_i8 deserialize_i16 deserialize_i32
        deserialize_i64 deserialize_i128 deserialize_u8 deserialize_u16 deserialize_u32
        deserialize_u64 deserialize_u128 deserialize_char deserialize_str deserialize_string
        deserialize_bytes deserialize_byte_buf deserialize_option deserialize_unit
        deserialize_seq deserialize_map deserialize_identifier
    }

    fn deserialize_f64<V: Visitor<'de>>(self, v: V) -> Result<V::Value, D::Error> {
        if self.null_is_nan {
            let mut w = self.wrap(v);
            w.unit_is_nan = true;
            self.de.deserialize_any(w)
        } else {
            let w = self.wrap(v);
            self.de.deserialize_f64(w)
        }
    }

    fn deserialize_f32<V: Visitor<'de>>(self, v: V) -> Result<V::Value, D::Error> {
        self.deserialize_f64(v)
    }

    fn deserialize_unit_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        v: V,
    ) -> Result<V::Value, D::Error> {
        let w = self.wrap(v);
        self.de.deserialize_unit_struct(name, w)
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        v: V,
    ) -> Result<V::Value, D::Error> {
        let w = self.wrap(v);
        self.de.deserialize_newtype_struct(name, w)
    }

    fn deserialize_tuple<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, D::Error> {
        let w = self.wrap(v);
        self.de.deserialize_tuple(len, w)
    }

    fn deserialize_tuple_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        len: usize,
        v: V,
    ) -> Result<V::Value, D::Error> {
        let w = self.wrap(v);
        self.de.deserialize_tuple_struct(name, len, w)
    }

    /// Only an object: serde_json would also read a struct's fields from a list by position.
    fn deserialize_struct<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, D::Error> {
        let w = self.wrap(v);
        self.de.deserialize_map(w)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        name: &'static str,
        variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, D::Error> {
        let w = self.wrap(v);
        self.de.deserialize_enum(name, variants, w)
    }

    /// Reached only for a key a struct without `deny_unknown_fields` does not know.
    fn deserialize_ignored_any<V: Visitor<'de>>(self, _v: V) -> Result<V::Value, D::Error> {
        Err(de::Error::custom(UNKNOWN_FIELD))
    }

    fn is_human_readable(&self) -> bool {
        self.de.is_human_readable()
    }
}

/// A visitor whose nested deserializers, lists, maps and enums are wrapped in [`Strict`].
struct Wrap<V> {
    v: V,
    null_is_nan: bool,
    /// This visitor wants a float: `null` is NaN.
    unit_is_nan: bool,
}

macro_rules! pass {
    ($($method:ident($t:ty))*) => {$(
        fn $method<E: de::Error>(self, x: $t) -> Result<Self::Value, E> {
            self.v.$method(x)
        }
    )*};
}

impl<'de, V: Visitor<'de>> Visitor<'de> for Wrap<V> {
    type Value = V::Value;

    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        self.v.expecting(f)
    }

    pass! {
        visit_bool(bool) visit_i8(i8) visit_i16(i16) visit_i32(i32) visit_i64(i64)
        visit_i128(i128) visit_u8(u8) visit_u16(u16) visit_u32(u32) visit_u64(u64)
        visit_u128(u128) visit_f32(f32) visit_f64(f64) visit_char(char) visit_str(&str)
        visit_borrowed_str(&'de str) visit_string(String) visit_bytes(&[u8])
        visit_borrowed_bytes(&'de [u8]) visit_byte_buf(Vec<u8>)
    }

    fn visit_none<E: de::Error>(self) -> Result<Self::Value, E> {
        self.v.visit_none()
    }

    fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
        if self.unit_is_nan {
            self.v.visit_f64(f64::NAN)
        } else {
            self.v.visit_unit()
        }
    }

    fn visit_some<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        self.v.visit_some(Strict {
            de: d,
            null_is_nan: self.null_is_nan,
        })
    }

    fn visit_newtype_struct<D: de::Deserializer<'de>>(self, d: D) -> Result<Self::Value, D::Error> {
        self.v.visit_newtype_struct(Strict {
            de: d,
            null_is_nan: self.null_is_nan,
        })
    }

    fn visit_seq<A: de::SeqAccess<'de>>(self, a: A) -> Result<Self::Value, A::Error> {
        self.v.visit_seq(Access {
            a,
            null_is_nan: self.null_is_nan,
        })
    }

    fn visit_map<A: de::MapAccess<'de>>(self, a: A) -> Result<Self::Value, A::Error> {
        self.v.visit_map(Access {
            a,
            null_is_nan: self.null_is_nan,
        })
    }

    fn visit_enum<A: de::EnumAccess<'de>>(self, a: A) -> Result<Self::Value, A::Error> {
        self.v.visit_enum(Access {
            a,
            null_is_nan: self.null_is_nan,
        })
    }
}

/// A list, map, enum or variant access whose values are read through [`Strict`].
struct Access<A> {
    a: A,
    null_is_nan: bool,
}

impl<A> Access<A> {
    fn seed<T>(&self, seed: T) -> Seed<T> {
        Seed {
            seed,
            null_is_nan: self.null_is_nan,
        }
    }
}

struct Seed<T> {
    seed: T,
    null_is_nan: bool,
}

impl<'de, T: DeserializeSeed<'de>> DeserializeSeed<'de> for Seed<T> {
    type Value = T::Value;

    fn deserialize<D: de::Deserializer<'de>>(self, d: D) -> Result<T::Value, D::Error> {
        self.seed.deserialize(Strict {
            de: d,
            null_is_nan: self.null_is_nan,
        })
    }
}

impl<'de, A: de::SeqAccess<'de>> de::SeqAccess<'de> for Access<A> {
    type Error = A::Error;

    fn next_element_seed<T: DeserializeSeed<'de>>(
        &mut self,
        seed: T,
    ) -> Result<Option<T::Value>, A::Error> {
        let s = self.seed(seed);
        self.a.next_element_seed(s)
    }

    fn size_hint(&self) -> Option<usize> {
        self.a.size_hint()
    }
}

impl<'de, A: de::MapAccess<'de>> de::MapAccess<'de> for Access<A> {
    type Error = A::Error;

    fn next_key_seed<K: DeserializeSeed<'de>>(
        &mut self,
        seed: K,
    ) -> Result<Option<K::Value>, A::Error> {
        let s = self.seed(seed);
        self.a.next_key_seed(s)
    }

    fn next_value_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<T::Value, A::Error> {
        let s = self.seed(seed);
        self.a.next_value_seed(s)
    }

    fn size_hint(&self) -> Option<usize> {
        self.a.size_hint()
    }
}

impl<'de, A: de::EnumAccess<'de>> de::EnumAccess<'de> for Access<A> {
    type Error = A::Error;
    type Variant = Access<A::Variant>;

    fn variant_seed<T: DeserializeSeed<'de>>(
        self,
        seed: T,
    ) -> Result<(T::Value, Self::Variant), A::Error> {
        let null_is_nan = self.null_is_nan;
        let s = self.seed(seed);
        let (value, variant) = self.a.variant_seed(s)?;
        Ok((
            value,
            Access {
                a: variant,
                null_is_nan,
            },
        ))
    }
}

impl<'de, A: de::VariantAccess<'de>> de::VariantAccess<'de> for Access<A> {
    type Error = A::Error;

    fn unit_variant(self) -> Result<(), A::Error> {
        self.a.unit_variant()
    }

    fn newtype_variant_seed<T: DeserializeSeed<'de>>(self, seed: T) -> Result<T::Value, A::Error> {
        let s = self.seed(seed);
        self.a.newtype_variant_seed(s)
    }

    fn tuple_variant<V: Visitor<'de>>(self, len: usize, v: V) -> Result<V::Value, A::Error> {
        let w = Wrap {
            v,
            null_is_nan: self.null_is_nan,
            unit_is_nan: false,
        };
        self.a.tuple_variant(len, w)
    }

    fn struct_variant<V: Visitor<'de>>(
        self,
        fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, A::Error> {
        let w = Wrap {
            v,
            null_is_nan: self.null_is_nan,
            unit_is_nan: false,
        };
        self.a.struct_variant(fields, w)
    }
}

// ---------------------------------------------------------------------------------------
// serde's messages in the page's words

/// serde's data-error message as `(field below the path, message)`: a missing, duplicated
/// or unknown field is named in the message, and becomes part of the field path here.
fn data_words(msg: &str) -> (Option<String>, String) {
    let backticked = |rest: &str| rest.split_once('`').map(|(name, _)| name.to_string());
    if let Some(rest) = msg.strip_prefix("invalid type: ") {
        if let Some((got, want)) = rest.split_once(", expected ") {
            return (
                None,
                format!("expected {}, got {}", expected(want), unexpected(got)),
            );
        }
    }
    if let Some(rest) = msg.strip_prefix("invalid value: ") {
        if let Some((got, want)) = rest.split_once(", expected ") {
            return (
                None,
                format!(
                    "{} is not allowed here: expected {}",
                    unexpected(got),
                    expected(want)
                ),
            );
        }
    }
    if let Some(rest) = msg.strip_prefix("invalid length ") {
        if let Some((n, want)) = rest.split_once(", expected ") {
            return (
                None,
                format!("expected {}, got a list of {n}", expected(want)),
            );
        }
    }
    if let Some(rest) = msg.strip_prefix("unknown variant `") {
        if let Some((name, want)) = rest.rsplit_once("`, expected ") {
            return (
                None,
                format!("{} is not one of: {}", echo(name), names(want)),
            );
        }
    }
    if let Some(rest) = msg.strip_prefix("unknown field `") {
        if let Some((name, want)) = rest.rsplit_once("`, expected ") {
            return (
                Some(name.to_string()),
                format!("{UNKNOWN_FIELD} (expected one of: {})", names(want)),
            );
        }
    }
    if let Some(name) = msg.strip_prefix("missing field `").and_then(backticked) {
        return (Some(name), "is missing".into());
    }
    if let Some(name) = msg.strip_prefix("duplicate field `").and_then(backticked) {
        return (Some(name), "appears twice".into());
    }
    let text = match msg {
        // serde_json's checks after a fixed-length list, and before an enum.
        "trailing characters" => "has more items than this field takes".into(),
        "expected value" => "expected one of the names listed for this field".into(),
        _ => syntax_words(msg),
    };
    (None, text)
}

/// serde's "one of `a`, `b`" (or "`a`", or "a or b") as "a, b".
fn names(list: &str) -> String {
    let list = list.strip_prefix("one of ").unwrap_or(list);
    sanitize(&list.replace('`', "").replace(" or ", ", "))
}

/// What serde says it wanted, in words.
fn expected(want: &str) -> String {
    match want {
        "f64" | "f32" => "a number".into(),
        "u8" | "u16" | "u32" | "u64" | "u128" | "usize" => "a whole number ≥ 0".into(),
        "i8" | "i16" | "i32" | "i64" | "i128" | "isize" => "a whole number".into(),
        "a boolean" => "true or false".into(),
        "a string" => "text".into(),
        "a sequence" => "a list".into(),
        "option" => "a value or null".into(),
        _ if want.starts_with("struct ") || want.starts_with("internally tagged enum") => {
            "an object".into()
        }
        _ if want.starts_with("enum ") => "one of the names listed for this field".into(),
        _ if want.starts_with("an array of length ") => {
            format!("a list of {}", &want["an array of length ".len()..])
        }
        _ if want.starts_with("fewer elements") => "fewer items".into(),
        _ => sanitize(want),
    }
}

/// What serde says it got (serde's and serde_json's `Unexpected` display), in words.
fn unexpected(got: &str) -> String {
    let ticked = |rest: &str| rest.trim_matches('`').to_string();
    if let Some(s) = got.strip_prefix("string ") {
        // serde quotes the text with Rust's Debug escapes; `echo` makes it safe either way.
        let inner = s.strip_prefix('"').and_then(|s| s.strip_suffix('"'));
        return format!("the text {}", echo(inner.unwrap_or(s)));
    }
    if let Some(b) = got.strip_prefix("boolean ") {
        return ticked(b);
    }
    if let Some(n) = got
        .strip_prefix("integer ")
        .or_else(|| got.strip_prefix("floating point "))
    {
        return format!("the number {}", sanitize(&ticked(n)));
    }
    match got {
        "null" | "unit value" | "Option value" => "null".into(),
        "sequence" => "a list".into(),
        "map" => "an object".into(),
        _ => sanitize(got),
    }
}

// ---------------------------------------------------------------------------------------
// Echoing input safely

/// A key as a field name: plain keys as they are, anything else quoted and escaped.
fn key_name(key: &str) -> String {
    let plain = !key.is_empty()
        && key.chars().count() <= MAX_ECHO_CHARS
        && key.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if plain {
        key.to_string()
    } else {
        echo(key)
    }
}

/// Input quoted for a message: at most 40 characters, and anything but letters, digits,
/// space and `-_.,:;()[]{}+*/=!?#%@$^~|` written as `\u{..}`.
fn echo(s: &str) -> String {
    let mut out = String::from("\"");
    for (n, c) in s.chars().enumerate() {
        if n == MAX_ECHO_CHARS {
            out.push('…');
            break;
        }
        if c.is_ascii_alphanumeric() || " -_.,:;()[]{}+*/=!?#%@$^~|".contains(c) {
            out.push(c);
        } else {
            let _ = write!(out, "\\u{{{:x}}}", c as u32);
        }
    }
    out.push('"');
    out
}

/// A message from elsewhere made safe to show: angle brackets, ampersands and quotes escaped,
/// length capped.
fn sanitize(msg: &str) -> String {
    let mut out = String::new();
    for (n, c) in msg.chars().enumerate() {
        if n == 300 {
            out.push('…');
            break;
        }
        match c {
            '<' | '>' | '&' | '"' | '\'' | '`' => {
                let _ = write!(out, "\\u{{{:x}}}", c as u32);
            }
            c if c.is_control() => out.push(' '),
            c => out.push(c),
        }
    }
    out
}
