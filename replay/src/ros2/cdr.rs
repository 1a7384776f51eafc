//! CDR with its 4-byte encapsulation header, as ROS 2 stores a message: the header says the
//! byte order (plain CDR, little or big endian); alignment counts from after it.

use byteorder::{BigEndian, LittleEndian};
use serde::{Deserialize, Serialize};

const CDR_BE: [u8; 2] = [0x00, 0x00];
const CDR_LE: [u8; 2] = [0x00, 0x01];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CdrError {
    #[error("{0} bytes is shorter than the 4-byte CDR encapsulation header")]
    NoHeader(usize),
    #[error(
        "encapsulation {0:#04x}{1:02x} is not plain CDR (XCDR2 and parameter lists are not read)"
    )]
    Encapsulation(u8, u8),
    #[error("{0}")]
    Decode(String),
}

/// Decodes one message; `T` may borrow byte sequences from `bytes`.
pub fn decode<'a, T: Deserialize<'a>>(bytes: &'a [u8]) -> Result<T, CdrError> {
    let (header, body) = bytes
        .split_first_chunk::<4>()
        .ok_or(CdrError::NoHeader(bytes.len()))?;
    let decoded = match [header[0], header[1]] {
        CDR_LE => cdr_encoding::from_bytes::<T, LittleEndian>(body),
        CDR_BE => cdr_encoding::from_bytes::<T, BigEndian>(body),
        _ => return Err(CdrError::Encapsulation(header[0], header[1])),
    };
    decoded
        .map(|(value, _)| value)
        .map_err(|e| CdrError::Decode(e.to_string()))
}

/// Encodes one message as little-endian CDR with its encapsulation header, into `out`.
pub fn encode_into<T: Serialize>(value: &T, out: &mut Vec<u8>) -> Result<(), CdrError> {
    out.clear();
    out.extend_from_slice(&[CDR_LE[0], CDR_LE[1], 0, 0]);
    // Straight into `out`: alignment counts from after the header, as the writer starts there.
    cdr_encoding::to_writer::<T, LittleEndian, _>(&mut *out, value)
        .map_err(|e| CdrError::Decode(e.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ros2::msgs::{Header, Time};

    #[test]
    fn a_header_goes_through_with_its_string_terminator() {
        let header = Header {
            stamp: Time {
                sec: 12,
                nanosec: 34,
            },
            frame_id: "livox_frame".into(),
        };
        let mut bytes = Vec::new();
        encode_into(&header, &mut bytes).unwrap();
        // sec, nanosec, then the string's length counts its NUL.
        assert_eq!(&bytes[..4], &[0, 1, 0, 0]);
        assert_eq!(bytes[12], 12);
        assert_eq!(*bytes.last().unwrap(), 0);
        assert_eq!(decode::<Header>(&bytes).unwrap(), header);
    }

    #[test]
    fn bad_headers_are_named() {
        assert_eq!(decode::<Header>(&[0, 1]), Err(CdrError::NoHeader(2)));
        assert!(matches!(
            decode::<Header>(&[0, 7, 0, 0]),
            Err(CdrError::Encapsulation(0, 7))
        ));
        assert!(matches!(
            decode::<Header>(&[0, 1, 0, 0, 1]),
            Err(CdrError::Decode(_))
        ));
    }
}
