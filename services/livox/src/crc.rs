//! The two checksums of the protocol. Livox-SDK2 uses FastCRC's `ccitt` (CRC-16/CCITT-FALSE:
//! polynomial 0x1021, initial 0xFFFF, no reflection) over a control frame's first 18 bytes,
//! and the standard CRC-32 (ISO-HDLC, as zlib) over payloads.

use ::crc::{Crc, CRC_16_IBM_3740, CRC_32_ISO_HDLC};

const CRC16: Crc<u16> = Crc::<u16>::new(&CRC_16_IBM_3740);
const CRC32: Crc<u32> = Crc::<u32>::new(&CRC_32_ISO_HDLC);

pub fn crc16_ccitt(bytes: &[u8]) -> u16 {
    CRC16.checksum(bytes)
}

pub fn crc32(bytes: &[u8]) -> u32 {
    CRC32.checksum(bytes)
}

/// CRC-32 over several pieces, as if they were one slice.
pub fn crc32_of(pieces: &[&[u8]]) -> u32 {
    let mut digest = CRC32.digest();
    for piece in pieces {
        digest.update(piece);
    }
    digest.finalize()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksums_match_their_catalogue_check_values() {
        // The catalogue's check value: the CRC of the ASCII digits "123456789".
        assert_eq!(crc16_ccitt(b"123456789"), 0x29B1);
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32_of(&[b"1234", b"56789"]), 0xCBF4_3926);
    }
}
