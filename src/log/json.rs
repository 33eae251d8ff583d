//! Allocation-free JSON writing into a reused byte buffer.
//!
//! The recorder encodes every message by hand into one `Vec<u8>` that it clears between
//! messages, so a steady-state write allocates nothing. Object keys that repeat in every message
//! (coordinate, actuator and frame names) are escaped once, when a layout is built, into a
//! [`Keys`] table; writing one is a `memcpy`.
//!
//! Numbers go through `serde_json` (shortest round-trip form, so the log is lossless). JSON has no
//! NaN or infinity: a non-finite number is written as `null`, as `serde_json` does.

use super::LogError;

/// Strings escaped once, each stored quoted (`"name"`) ready to copy into a message as an object
/// key (followed by `:`) or a string value.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub(crate) struct Keys {
    bytes: Vec<u8>,
    ends: Vec<usize>,
}

impl Keys {
    /// Escapes and quotes each of `names`.
    pub(crate) fn new<S: AsRef<str>>(names: &[S]) -> Self {
        let mut keys = Self::default();
        for name in names {
            // Writing a string into a Vec cannot fail.
            let _ = str_value(&mut keys.bytes, name.as_ref());
            keys.ends.push(keys.bytes.len());
        }
        keys
    }

    /// The quoted, escaped string `i`.
    pub(crate) fn get(&self, i: usize) -> &[u8] {
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        &self.bytes[start..self.ends[i]]
    }
}

/// Appends a JSON string (quoted and escaped).
pub(crate) fn str_value(out: &mut Vec<u8>, s: &str) -> Result<(), LogError> {
    serde_json::to_writer(out, s).map_err(LogError::Json)
}

/// Appends a JSON number in shortest round-trip form, or `null` if `x` is not finite.
pub(crate) fn f64_value(out: &mut Vec<u8>, x: f64) -> Result<(), LogError> {
    serde_json::to_writer(out, &x).map_err(LogError::Json)
}

/// Appends an unsigned integer.
pub(crate) fn u64_value(out: &mut Vec<u8>, x: u64) -> Result<(), LogError> {
    serde_json::to_writer(out, &x).map_err(LogError::Json)
}

/// Appends `{"k0":x0,"k1":x1,...}` with the keys of `keys` and the values of `xs` (same length).
pub(crate) fn keyed_f64s(out: &mut Vec<u8>, keys: &Keys, xs: &[f64]) -> Result<(), LogError> {
    out.push(b'{');
    for (i, &x) in xs.iter().enumerate() {
        if i > 0 {
            out.push(b',');
        }
        out.extend_from_slice(keys.get(i));
        out.push(b':');
        f64_value(out, x)?;
    }
    out.push(b'}');
    Ok(())
}

/// Appends `{"x":..,"y":..,"z":..}`.
pub(crate) fn vec3(out: &mut Vec<u8>, v: [f64; 3]) -> Result<(), LogError> {
    out.extend_from_slice(b"{\"x\":");
    f64_value(out, v[0])?;
    out.extend_from_slice(b",\"y\":");
    f64_value(out, v[1])?;
    out.extend_from_slice(b",\"z\":");
    f64_value(out, v[2])?;
    out.push(b'}');
    Ok(())
}

/// Appends `{"x":..,"y":..,"z":..,"w":..}` from a quaternion given as `[x, y, z, w]`.
pub(crate) fn quat_xyzw(out: &mut Vec<u8>, q: [f64; 4]) -> Result<(), LogError> {
    out.extend_from_slice(b"{\"x\":");
    f64_value(out, q[0])?;
    out.extend_from_slice(b",\"y\":");
    f64_value(out, q[1])?;
    out.extend_from_slice(b",\"z\":");
    f64_value(out, q[2])?;
    out.extend_from_slice(b",\"w\":");
    f64_value(out, q[3])?;
    out.push(b'}');
    Ok(())
}

/// Appends a Foxglove `time` object `{"sec":..,"nsec":..}` for `t_ns` nanoseconds.
pub(crate) fn timestamp(out: &mut Vec<u8>, t_ns: u64) -> Result<(), LogError> {
    out.extend_from_slice(b"{\"sec\":");
    u64_value(out, t_ns / 1_000_000_000)?;
    out.extend_from_slice(b",\"nsec\":");
    u64_value(out, t_ns % 1_000_000_000)?;
    out.push(b'}');
    Ok(())
}

/// Appends `data` as a quoted standard base64 string (RFC 4648, with padding).
pub(crate) fn base64_value(out: &mut Vec<u8>, data: &[u8]) {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    out.reserve(data.len().div_ceil(3) * 4 + 2);
    out.push(b'"');
    for group in data.chunks(3) {
        let b = [
            group[0],
            *group.get(1).unwrap_or(&0),
            *group.get(2).unwrap_or(&0),
        ];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        let sextet = |shift: u32| ALPHABET[((n >> shift) & 0x3f) as usize];
        out.push(sextet(18));
        out.push(sextet(12));
        out.push(if group.len() > 1 { sextet(6) } else { b'=' });
        out.push(if group.len() > 2 { sextet(0) } else { b'=' });
    }
    out.push(b'"');
}

#[cfg(test)]
mod tests {
    use super::*;

    fn text(f: impl FnOnce(&mut Vec<u8>)) -> String {
        let mut out = Vec::new();
        f(&mut out);
        String::from_utf8(out).expect("utf8")
    }

    #[test]
    fn keyed_numbers_escape_names_and_write_null_for_nan() {
        let keys = Keys::new(&["a", "b\"c", "d"]);
        let s = text(|out| keyed_f64s(out, &keys, &[1.0, -0.5, f64::NAN]).expect("encode"));
        assert_eq!(s, r#"{"a":1.0,"b\"c":-0.5,"d":null}"#);
    }

    #[test]
    fn numbers_round_trip_exactly() {
        let x = 0.1 + 0.2;
        let s = text(|out| f64_value(out, x).expect("encode"));
        assert_eq!(s.parse::<f64>().expect("parse"), x);
    }

    #[test]
    fn timestamp_splits_seconds_and_nanoseconds() {
        let s = text(|out| timestamp(out, 12_000_000_345).expect("encode"));
        assert_eq!(s, r#"{"sec":12,"nsec":345}"#);
    }

    #[test]
    fn base64_matches_rfc4648_vectors() {
        let cases = [
            ("", ""),
            ("f", "Zg=="),
            ("fo", "Zm8="),
            ("foo", "Zm9v"),
            ("foob", "Zm9vYg=="),
            ("fooba", "Zm9vYmE="),
            ("foobar", "Zm9vYmFy"),
        ];
        for (input, expected) in cases {
            let s = text(|out| base64_value(out, input.as_bytes()));
            assert_eq!(s, format!("\"{expected}\""), "input {input:?}");
        }
    }
}
