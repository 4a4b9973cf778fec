//! OMG CDR (XCDR1), the serialisation of ROS 2 messages as `ros2 bag` stores them: a
//! 4-byte encapsulation header (`00 01` little-endian, `00 00` big-endian, two option
//! bytes), then the fields, each primitive aligned to its own size counted from the
//! end of that header.

/// Why a CDR payload could not be read.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum CdrError {
    /// Fewer bytes than the field needs.
    Truncated {
        /// Field being read.
        field: &'static str,
        /// Offset it starts at (after the encapsulation header).
        offset: usize,
        /// Bytes it needs.
        need: usize,
        /// Bytes the payload has.
        len: usize,
    },
    /// An encapsulation other than plain CDR (PL_CDR, XCDR2 ...).
    Encapsulation([u8; 2]),
    /// A string that is not UTF-8 or lacks its terminating NUL.
    BadString(&'static str),
}

impl std::fmt::Display for CdrError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            CdrError::Truncated {
                field,
                offset,
                need,
                len,
            } => write!(
                f,
                "CDR message ends inside field `{field}` (needs {need} bytes at offset {offset}, the message has {len})"
            ),
            CdrError::Encapsulation(k) => write!(
                f,
                "CDR encapsulation {:02x} {:02x}: expected plain CDR (00 00 big-endian or 00 01 little-endian)",
                k[0], k[1]
            ),
            CdrError::BadString(field) => {
                write!(f, "CDR string `{field}` is not NUL-terminated UTF-8")
            }
        }
    }
}

/// Reads the fields of one CDR payload in order.
pub struct CdrReader<'a> {
    body: &'a [u8],
    pos: usize,
    little: bool,
}

impl<'a> CdrReader<'a> {
    /// Checks the encapsulation header.
    pub fn new(data: &'a [u8]) -> Result<Self, CdrError> {
        if data.len() < 4 {
            return Err(CdrError::Truncated {
                field: "encapsulation header",
                offset: 0,
                need: 4,
                len: data.len(),
            });
        }
        let little = match [data[0], data[1]] {
            [0, 0] => false,
            [0, 1] => true,
            k => return Err(CdrError::Encapsulation(k)),
        };
        Ok(CdrReader {
            body: &data[4..],
            pos: 0,
            little,
        })
    }

    /// Whether the payload is little-endian.
    pub fn little_endian(&self) -> bool {
        self.little
    }

    fn take(&mut self, field: &'static str, n: usize, align: usize) -> Result<&'a [u8], CdrError> {
        let start = self.pos.div_ceil(align) * align;
        let end = start.checked_add(n).filter(|&e| e <= self.body.len());
        match end {
            Some(end) => {
                self.pos = end;
                Ok(&self.body[start..end])
            }
            None => Err(CdrError::Truncated {
                field,
                offset: start,
                need: n,
                len: self.body.len(),
            }),
        }
    }

    /// A `uint8` (or `bool`).
    pub fn u8(&mut self, field: &'static str) -> Result<u8, CdrError> {
        Ok(self.take(field, 1, 1)?[0])
    }

    /// A `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32, CdrError> {
        let b: [u8; 4] = self.take(field, 4, 4)?.try_into().unwrap();
        Ok(if self.little {
            u32::from_le_bytes(b)
        } else {
            u32::from_be_bytes(b)
        })
    }

    /// An `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32, CdrError> {
        Ok(self.u32(field)? as i32)
    }

    /// A `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64, CdrError> {
        let b: [u8; 8] = self.take(field, 8, 8)?.try_into().unwrap();
        Ok(if self.little {
            f64::from_le_bytes(b)
        } else {
            f64::from_be_bytes(b)
        })
    }

    /// A `string` (length with the NUL, bytes, NUL).
    pub fn string(&mut self, field: &'static str) -> Result<&'a str, CdrError> {
        let n = self.u32(field)? as usize;
        if n == 0 {
            return Ok("");
        }
        let b = self.take(field, n, 1)?;
        if b[n - 1] != 0 {
            return Err(CdrError::BadString(field));
        }
        std::str::from_utf8(&b[..n - 1]).map_err(|_| CdrError::BadString(field))
    }

    /// A `uint8[]` (length, bytes), borrowed.
    pub fn bytes(&mut self, field: &'static str) -> Result<&'a [u8], CdrError> {
        let n = self.u32(field)? as usize;
        self.take(field, n, 1)
    }

    /// A `float64[]` of any length into `out` (cleared first).
    pub fn f64_seq(&mut self, field: &'static str, out: &mut Vec<f64>) -> Result<(), CdrError> {
        let n = self.u32(field)? as usize;
        out.clear();
        if n > self.body.len() / 8 + 1 {
            return Err(CdrError::Truncated {
                field,
                offset: self.pos,
                need: n * 8,
                len: self.body.len(),
            });
        }
        for _ in 0..n {
            out.push(self.f64(field)?);
        }
        Ok(())
    }
}

/// Writes a little-endian CDR payload.
#[derive(Debug, Default, Clone)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    /// Starts a payload (encapsulation header included).
    pub fn new() -> Self {
        CdrWriter {
            buf: vec![0, 1, 0, 0],
        }
    }

    /// Clears it for the next message, keeping the allocation.
    pub fn reset(&mut self) {
        self.buf.clear();
        self.buf.extend_from_slice(&[0, 1, 0, 0]);
    }

    fn align(&mut self, a: usize) {
        let pos = self.buf.len() - 4;
        let pad = pos.div_ceil(a) * a - pos;
        self.buf.extend(std::iter::repeat_n(0u8, pad));
    }

    /// A `uint8` (or `bool`).
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// A `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// An `int32`.
    pub fn i32(&mut self, v: i32) {
        self.u32(v as u32);
    }
    /// A `float32`.
    pub fn f32(&mut self, v: f32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// A `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// A `uint8[]`.
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    /// The payload so far.
    pub fn as_bytes(&self) -> &[u8] {
        &self.buf
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_with_alignment() {
        let mut w = CdrWriter::new();
        w.u8(7);
        w.f64(1.5);
        w.string("abc");
        w.u32(42);
        w.bytes(&[1, 2, 3]);
        w.f64(-2.0);
        let b = w.as_bytes().to_vec();
        // u8 at 0, f64 at 8, string length at 16.
        assert_eq!(&b[4 + 8..4 + 16], &1.5f64.to_le_bytes());
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u8("a").unwrap(), 7);
        assert_eq!(r.f64("b").unwrap(), 1.5);
        assert_eq!(r.string("c").unwrap(), "abc");
        assert_eq!(r.u32("d").unwrap(), 42);
        assert_eq!(r.bytes("e").unwrap(), &[1, 2, 3]);
        assert_eq!(r.f64("f").unwrap(), -2.0);
        assert!(matches!(r.u32("g"), Err(CdrError::Truncated { .. })));
    }

    #[test]
    fn big_endian_and_bad_headers() {
        let b = [0u8, 0, 0, 0, 0, 0, 1, 2];
        let mut r = CdrReader::new(&b).unwrap();
        assert_eq!(r.u32("x").unwrap(), 0x0102);
        assert!(matches!(
            CdrReader::new(&[0, 3, 0, 0]),
            Err(CdrError::Encapsulation([0, 3]))
        ));
        assert!(CdrReader::new(&[0, 1]).is_err());
        // A length past the end.
        let b = [0u8, 1, 0, 0, 255, 255, 255, 255];
        let mut r = CdrReader::new(&b).unwrap();
        assert!(r.bytes("data").is_err());
        let mut v = Vec::new();
        let mut r = CdrReader::new(&b).unwrap();
        assert!(r.f64_seq("d", &mut v).is_err());
    }
}
