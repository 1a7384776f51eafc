//! LZF decompression (the format of liblzf, used by PCD `binary_compressed`).
//!
//! A stream of runs, each opened by a control byte `c`:
//! - `c < 32`: a literal run of `c + 1` bytes follows;
//! - else a back-reference: length `(c >> 5) + 2` (when `c >> 5 == 7`, plus the next byte),
//!   offset `((c & 0x1f) << 8 | next byte) + 1` back from the end of the output so far.

/// What went wrong, and at which byte of the compressed input.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct LzfError {
    /// Offset of the control byte of the bad run in the compressed input.
    pub at: usize,
    pub what: String,
}

/// Decompresses `input`, which must expand to exactly `expected` bytes.
pub(crate) fn decompress(input: &[u8], expected: usize) -> Result<Vec<u8>, LzfError> {
    // A 3-byte back-reference yields at most 264 bytes: nothing expands more than 88 times,
    // so a lying size field cannot make us allocate more than that.
    let mut out: Vec<u8> = Vec::with_capacity(expected.min(input.len().saturating_mul(88)));
    let mut ip = 0usize;
    while ip < input.len() {
        let at = ip;
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let lit = input.get(ip..ip + len).ok_or_else(|| LzfError {
                at,
                what: format!(
                    "literal run of {len} bytes overruns the input ({} bytes left)",
                    input.len() - ip
                ),
            })?;
            if out.len() + len > expected {
                return Err(LzfError {
                    at,
                    what: format!(
                        "literal run of {len} bytes overflows the output ({} of {expected} bytes written)",
                        out.len()
                    ),
                });
            }
            out.extend_from_slice(lit);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let extra = *input.get(ip).ok_or_else(|| LzfError {
                    at,
                    what: "back-reference length byte missing at end of input".to_string(),
                })?;
                len += extra as usize;
                ip += 1;
            }
            let low = *input.get(ip).ok_or_else(|| LzfError {
                at,
                what: "back-reference offset byte missing at end of input".to_string(),
            })?;
            ip += 1;
            len += 2;
            let back = (((ctrl & 0x1f) << 8) | low as usize) + 1;
            if back > out.len() {
                return Err(LzfError {
                    at,
                    what: format!(
                        "bad back-reference: offset {back} bytes back but only {} bytes decoded",
                        out.len()
                    ),
                });
            }
            if out.len() + len > expected {
                return Err(LzfError {
                    at,
                    what: format!(
                        "back-reference of {len} bytes overflows the output ({} of {expected} bytes written)",
                        out.len()
                    ),
                });
            }
            let start = out.len() - back;
            if back >= len {
                out.extend_from_within(start..start + len);
            } else {
                // Overlapping copy: repeats the last `back` bytes.
                for k in 0..len {
                    let b = out[start + k];
                    out.push(b);
                }
            }
        }
    }
    if out.len() != expected {
        return Err(LzfError {
            at: input.len(),
            what: format!(
                "LZF data ends after {} decompressed bytes, expected {expected}",
                out.len()
            ),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literal_and_overlapping_back_reference() {
        // "abc" then a 6-byte copy from 3 back: "abcabcabc".
        let data = [2, b'a', b'b', b'c', (4 << 5), 2];
        assert_eq!(decompress(&data, 9).unwrap(), b"abcabcabc");
        // Long back-reference with the extra length byte: 1 literal + (7+3+2)=12 copies.
        let data = [0, b'z', (7 << 5), 3, 0];
        assert_eq!(decompress(&data, 13).unwrap(), vec![b'z'; 13]);
    }

    #[test]
    fn errors_not_panics() {
        assert!(decompress(&[5, 1, 2], 6)
            .unwrap_err()
            .what
            .contains("overruns"));
        assert!(decompress(&[0x20, 0], 3)
            .unwrap_err()
            .what
            .contains("back-reference"));
        assert!(decompress(&[0xe0], 10)
            .unwrap_err()
            .what
            .contains("missing"));
        assert!(decompress(&[0, 1], 5)
            .unwrap_err()
            .what
            .contains("ends after 1"));
        assert!(decompress(&[2, 1, 2, 3], 2)
            .unwrap_err()
            .what
            .contains("overflows"));
    }
}
