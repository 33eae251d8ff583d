//! LCM marshalling primitives (ecosystem.md §1.4; lcm-proj/lcm:docs/content/lcm-type-ref.md):
//! big-endian two's-complement integers, IEEE-754 big-endian floats, `boolean` as one byte,
//! `string` as a u32 length that counts the trailing NUL, the UTF-8 bytes and the NUL; arrays
//! without a length prefix.
//!
//! [`Reader`] never panics: every read checks the remaining length and returns a typed
//! [`DecodeError`], and a variable array is only allocated after checking that the bytes for it
//! are there (each string takes at least 5 bytes, each double 8), so a hostile length cannot
//! make it allocate more than the datagram's size.

/// Why a payload could not be decoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum DecodeError {
    /// The first 8 bytes are not the expected type's fingerprint.
    #[error("fingerprint {found:#018x} is not {type_name}'s {expected:#018x}")]
    Fingerprint {
        /// The expected type.
        type_name: &'static str,
        /// Its fingerprint.
        expected: u64,
        /// What the payload carried.
        found: u64,
    },
    /// The payload ended before `field` was complete.
    #[error("truncated at `{field}`: need {need} more bytes at offset {at}, {have} left")]
    Truncated {
        /// The field being read.
        field: &'static str,
        /// Byte offset.
        at: usize,
        /// Bytes needed.
        need: usize,
        /// Bytes left.
        have: usize,
    },
    /// A count is negative or larger than the payload can hold.
    #[error("bad length {value} for `{field}`")]
    Length {
        /// The count's field.
        field: &'static str,
        /// Its value.
        value: i64,
    },
    /// A string is not NUL-terminated valid UTF-8.
    #[error("bad string in `{field}`: {why}")]
    String {
        /// The field.
        field: &'static str,
        /// What is wrong.
        why: &'static str,
    },
    /// A boolean byte other than 0 or 1.
    #[error("bad boolean {value} in `{field}`")]
    Boolean {
        /// The field.
        field: &'static str,
        /// The byte.
        value: u8,
    },
    /// Bytes left after the message.
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
}

/// Why a message could not be encoded.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum EncodeError {
    /// Two arrays that share a count have different lengths (e.g. `names.len() != values.len()`).
    #[error("inconsistent lengths: `{a}` has {na} entries, `{b}` has {nb}")]
    Lengths {
        /// First array.
        a: &'static str,
        /// Its length.
        na: usize,
        /// Second array.
        b: &'static str,
        /// Its length.
        nb: usize,
    },
    /// A count does not fit in the wire's `int32_t`.
    #[error("`{0}` has too many entries for an int32_t count")]
    TooLong(&'static str),
    /// A string contains a NUL byte (it would be cut short on the wire).
    #[error("string in `{0}` contains a NUL byte")]
    Nul(&'static str),
}

/// Appends LCM-encoded values to a byte buffer.
#[derive(Debug)]
pub struct Writer<'a> {
    /// The buffer.
    pub buf: &'a mut Vec<u8>,
}

impl Writer<'_> {
    /// `int8_t`
    pub fn i8(&mut self, x: i8) {
        self.buf.push(x as u8);
    }
    /// `int16_t`
    pub fn i16(&mut self, x: i16) {
        self.buf.extend_from_slice(&x.to_be_bytes());
    }
    /// `int32_t`
    pub fn i32(&mut self, x: i32) {
        self.buf.extend_from_slice(&x.to_be_bytes());
    }
    /// `int64_t`
    pub fn i64(&mut self, x: i64) {
        self.buf.extend_from_slice(&x.to_be_bytes());
    }
    /// The fingerprint (u64 BE).
    pub fn u64(&mut self, x: u64) {
        self.buf.extend_from_slice(&x.to_be_bytes());
    }
    /// `double`
    pub fn f64(&mut self, x: f64) {
        self.buf.extend_from_slice(&x.to_bits().to_be_bytes());
    }
    /// `boolean`
    pub fn bool(&mut self, x: bool) {
        self.buf.push(u8::from(x));
    }
    /// `double[n]`
    pub fn f64s(&mut self, xs: &[f64]) {
        for &x in xs {
            self.f64(x);
        }
    }
    /// `string`; refuses embedded NULs.
    pub fn string(&mut self, field: &'static str, s: &str) -> Result<(), EncodeError> {
        if s.as_bytes().contains(&0) {
            return Err(EncodeError::Nul(field));
        }
        let n = u32::try_from(s.len() + 1).map_err(|_| EncodeError::TooLong(field))?;
        self.buf.extend_from_slice(&n.to_be_bytes());
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
        Ok(())
    }
    /// `string[n]`
    pub fn strings<S: AsRef<str>>(
        &mut self,
        field: &'static str,
        xs: &[S],
    ) -> Result<(), EncodeError> {
        for s in xs {
            self.string(field, s.as_ref())?;
        }
        Ok(())
    }
}

/// A count as the wire's `int32_t`, checked against the lengths of the arrays it sizes.
pub fn count(arrays: &[(&'static str, usize)]) -> Result<i32, EncodeError> {
    let (a, na) = arrays[0];
    for &(b, nb) in &arrays[1..] {
        if nb != na {
            return Err(EncodeError::Lengths { a, na, b, nb });
        }
    }
    i32::try_from(na).map_err(|_| EncodeError::TooLong(a))
}

/// Reads LCM-encoded values from a byte slice, checking every length.
#[derive(Debug)]
pub struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// Starts at the beginning of `buf`.
    pub fn new(buf: &'a [u8]) -> Self {
        Self { buf, at: 0 }
    }

    /// Bytes not read yet.
    pub fn remaining(&self) -> usize {
        self.buf.len() - self.at
    }

    fn take(&mut self, field: &'static str, n: usize) -> Result<&'a [u8], DecodeError> {
        if self.remaining() < n {
            return Err(DecodeError::Truncated {
                field,
                at: self.at,
                need: n,
                have: self.remaining(),
            });
        }
        let s = &self.buf[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }

    fn array<const N: usize>(&mut self, field: &'static str) -> Result<[u8; N], DecodeError> {
        let s = self.take(field, N)?;
        let mut a = [0u8; N];
        a.copy_from_slice(s);
        Ok(a)
    }

    /// Checks the fingerprint of type `type_name`.
    pub fn fingerprint(
        &mut self,
        type_name: &'static str,
        expected: u64,
    ) -> Result<(), DecodeError> {
        let found = u64::from_be_bytes(self.array::<8>("fingerprint")?);
        if found != expected {
            return Err(DecodeError::Fingerprint {
                type_name,
                expected,
                found,
            });
        }
        Ok(())
    }
    /// `int8_t`
    pub fn i8(&mut self, field: &'static str) -> Result<i8, DecodeError> {
        Ok(self.array::<1>(field)?[0] as i8)
    }
    /// `int16_t`
    pub fn i16(&mut self, field: &'static str) -> Result<i16, DecodeError> {
        Ok(i16::from_be_bytes(self.array(field)?))
    }
    /// `int32_t`
    pub fn i32(&mut self, field: &'static str) -> Result<i32, DecodeError> {
        Ok(i32::from_be_bytes(self.array(field)?))
    }
    /// `int64_t`
    pub fn i64(&mut self, field: &'static str) -> Result<i64, DecodeError> {
        Ok(i64::from_be_bytes(self.array(field)?))
    }
    /// `double`
    pub fn f64(&mut self, field: &'static str) -> Result<f64, DecodeError> {
        Ok(f64::from_bits(u64::from_be_bytes(self.array(field)?)))
    }
    /// `boolean` (0 or 1).
    pub fn bool(&mut self, field: &'static str) -> Result<bool, DecodeError> {
        match self.array::<1>(field)?[0] {
            0 => Ok(false),
            1 => Ok(true),
            value => Err(DecodeError::Boolean { field, value }),
        }
    }

    /// A count (`int32_t`) for arrays whose elements take at least `min_elem` bytes each: must
    /// be >= 0 and fit in what is left.
    pub fn count(&mut self, field: &'static str, min_elem: usize) -> Result<usize, DecodeError> {
        let n = self.i32(field)?;
        self.check_count(field, n, min_elem)
    }

    /// Checks an already-read count against the bytes left.
    pub fn check_count(
        &self,
        field: &'static str,
        n: i32,
        min_elem: usize,
    ) -> Result<usize, DecodeError> {
        let Ok(n) = usize::try_from(n) else {
            return Err(DecodeError::Length {
                field,
                value: i64::from(n),
            });
        };
        if n.saturating_mul(min_elem) > self.remaining() {
            return Err(DecodeError::Length {
                field,
                value: n as i64,
            });
        }
        Ok(n)
    }

    /// `double[n]` into `out` (cleared first).
    pub fn f64s(
        &mut self,
        field: &'static str,
        n: usize,
        out: &mut Vec<f64>,
    ) -> Result<(), DecodeError> {
        let bytes = self.take(field, n.saturating_mul(8))?;
        out.clear();
        out.extend(
            bytes
                .chunks_exact(8)
                .map(|c| f64::from_bits(u64::from_be_bytes(c.try_into().unwrap_or([0; 8])))),
        );
        Ok(())
    }

    /// A `string`, borrowed.
    pub fn str(&mut self, field: &'static str) -> Result<&'a str, DecodeError> {
        let n = u32::from_be_bytes(self.array(field)?) as usize;
        if n == 0 {
            return Err(DecodeError::String {
                field,
                why: "length 0 (the length counts the NUL)",
            });
        }
        let bytes = self.take(field, n)?;
        let (text, nul) = bytes.split_at(n - 1);
        if nul != [0] {
            return Err(DecodeError::String {
                field,
                why: "not NUL-terminated",
            });
        }
        std::str::from_utf8(text).map_err(|_| DecodeError::String {
            field,
            why: "not UTF-8",
        })
    }

    /// A `string` into `out`, reusing its allocation.
    pub fn string_into(
        &mut self,
        field: &'static str,
        out: &mut String,
    ) -> Result<(), DecodeError> {
        let s = self.str(field)?;
        out.clear();
        out.push_str(s);
        Ok(())
    }

    /// `string[n]` into `out`, reusing the strings already there.
    pub fn strings(
        &mut self,
        field: &'static str,
        n: usize,
        out: &mut Vec<String>,
    ) -> Result<(), DecodeError> {
        if n.saturating_mul(5) > self.remaining() {
            return Err(DecodeError::Length {
                field,
                value: n as i64,
            });
        }
        out.truncate(n);
        for k in 0..n {
            if k < out.len() {
                let s = self.str(field)?;
                if out[k] != s {
                    out[k].clear();
                    out[k].push_str(s);
                }
            } else {
                out.push(self.str(field)?.to_owned());
            }
        }
        Ok(())
    }

    /// Fails if bytes are left.
    pub fn finish(&self) -> Result<(), DecodeError> {
        match self.remaining() {
            0 => Ok(()),
            n => Err(DecodeError::Trailing(n)),
        }
    }
}
