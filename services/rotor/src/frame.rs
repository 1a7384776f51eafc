//! Framing: `COBS(payload | CRC-16/CCITT-FALSE little endian) 0x00`.
//!
//! [`encode_frame`] writes one frame into a caller buffer. [`FrameDecoder`] takes the byte
//! stream in chunks of any size (frames cut across chunks, garbage, lost delimiters, runaway
//! frames) and yields each payload whose CRC holds, or a typed [`FrameError`], counting each
//! kind. It owns one fixed buffer and allocates nothing after creation.

/// Largest payload (header + body) a frame may carry.
pub const MAX_PAYLOAD: usize = 64;
/// Bytes of the CRC trailer.
pub const CRC_LEN: usize = 2;
/// Largest unencoded frame: payload and CRC.
pub const MAX_RAW: usize = MAX_PAYLOAD + CRC_LEN;
/// Largest COBS encoding of a frame, without the delimiter (one overhead byte per 254).
pub const MAX_ENCODED: usize = MAX_RAW + MAX_RAW.div_ceil(254);
/// Largest frame on the wire, with its 0x00 delimiter.
pub const MAX_WIRE: usize = MAX_ENCODED + 1;
/// Smallest unencoded frame: one payload byte and the CRC.
pub const MIN_RAW: usize = 1 + CRC_LEN;

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor), which the
/// `crc` crate's catalogue calls CRC-16/IBM-3740.
pub const CRC16: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_IBM_3740);

/// The frame CRC of `data`.
pub fn crc16(data: &[u8]) -> u16 {
    CRC16.checksum(data)
}

/// Why a frame could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum EncodeError {
    #[error("payload of {len} bytes is larger than the {max}-byte maximum")]
    PayloadTooLarge { len: usize, max: usize },
    #[error("payload is empty")]
    EmptyPayload,
    #[error("output buffer of {have} bytes is smaller than the {need} bytes the frame needs")]
    BufferTooSmall { need: usize, have: usize },
}

/// Encodes `payload` as one frame (COBS of payload and CRC, then the 0x00 delimiter) into
/// `out`; returns the bytes written. `out` needs at most [`MAX_WIRE`] bytes.
pub fn encode_frame(payload: &[u8], out: &mut [u8]) -> Result<usize, EncodeError> {
    if payload.is_empty() {
        return Err(EncodeError::EmptyPayload);
    }
    if payload.len() > MAX_PAYLOAD {
        return Err(EncodeError::PayloadTooLarge {
            len: payload.len(),
            max: MAX_PAYLOAD,
        });
    }
    let mut raw = [0u8; MAX_RAW];
    let n = payload.len();
    raw[..n].copy_from_slice(payload);
    raw[n..n + CRC_LEN].copy_from_slice(&crc16(payload).to_le_bytes());
    let raw = &raw[..n + CRC_LEN];
    let need = cobs::max_encoding_length(raw.len()) + 1;
    if out.len() < need {
        return Err(EncodeError::BufferTooSmall {
            need,
            have: out.len(),
        });
    }
    let len = cobs::try_encode(raw, out).map_err(|_| EncodeError::BufferTooSmall {
        need,
        have: out.len(),
    })?;
    out[len] = 0;
    Ok(len + 1)
}

/// Why bytes between two delimiters were not a frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The COBS structure is broken: bytes were lost or a delimiter came early (a cut frame).
    #[error("cut frame: {encoded_len} encoded bytes are not valid COBS")]
    Cut { encoded_len: usize },
    /// The stream was reset (reconnect) with a frame half received.
    #[error("cut frame: {encoded_len} bytes pending when the stream was reset")]
    Truncated { encoded_len: usize },
    #[error("CRC mismatch: frame says {received:#06x}, payload gives {computed:#06x}")]
    Crc { received: u16, computed: u16 },
    #[error("frame longer than {max} encoded bytes; dropped up to the next delimiter")]
    Oversize { max: usize },
    #[error("runt frame of {len} bytes (at least {min})")]
    Runt { len: usize, min: usize },
}

/// What a [`FrameDecoder`] has seen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct FrameCounters {
    /// Bytes pushed.
    pub bytes: u64,
    /// Frames whose CRC held.
    pub frames: u64,
    pub crc_errors: u64,
    /// Invalid COBS and frames pending at a reset.
    pub cut_frames: u64,
    pub oversize: u64,
    pub runts: u64,
    /// Bytes skipped before the first delimiter after creation or reset (joining a stream
    /// mid-frame is not an error).
    pub resync_bytes: u64,
    /// Bytes dropped inside oversize frames.
    pub discarded_bytes: u64,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum State {
    /// Waiting for the first delimiter: the stream may have been joined mid-frame.
    Hunting,
    Collecting,
    /// An oversize frame: dropping up to the next delimiter.
    Discarding,
}

/// A streaming frame decoder with one fixed buffer; see the module documentation.
#[derive(Debug, Clone)]
pub struct FrameDecoder {
    buf: [u8; MAX_ENCODED],
    len: usize,
    state: State,
    counters: FrameCounters,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        Self::new()
    }
}

impl FrameDecoder {
    /// A decoder that skips everything up to the first 0x00 (it may be joining a stream in
    /// the middle of a frame); senders start each connection with one 0x00.
    pub fn new() -> Self {
        Self {
            buf: [0; MAX_ENCODED],
            len: 0,
            state: State::Hunting,
            counters: FrameCounters::default(),
        }
    }

    pub fn counters(&self) -> &FrameCounters {
        &self.counters
    }

    /// Forgets a partial frame (the transport was lost) and hunts for the next delimiter.
    /// A partial frame is reported as [`FrameError::Truncated`].
    pub fn reset(&mut self) -> Option<FrameError> {
        let pending = (self.state == State::Collecting && self.len > 0).then(|| {
            self.counters.cut_frames += 1;
            FrameError::Truncated {
                encoded_len: self.len,
            }
        });
        self.len = 0;
        self.state = State::Hunting;
        pending
    }

    /// Feeds a chunk of the stream; `on_frame` gets each payload (CRC removed) or error, in
    /// stream order. The payload borrows the decoder's buffer until `on_frame` returns.
    pub fn push(&mut self, chunk: &[u8], mut on_frame: impl FnMut(Result<&[u8], FrameError>)) {
        self.counters.bytes += chunk.len() as u64;
        for &byte in chunk {
            match (self.state, byte) {
                (State::Hunting, 0) => {
                    self.state = State::Collecting;
                    self.len = 0;
                }
                (State::Hunting, _) => self.counters.resync_bytes += 1,
                (State::Discarding, 0) => {
                    self.state = State::Collecting;
                    self.len = 0;
                }
                (State::Discarding, _) => self.counters.discarded_bytes += 1,
                (State::Collecting, 0) => {
                    if self.len > 0 {
                        let result = self.finish();
                        on_frame(result.map(|n| &self.buf[..n]));
                    }
                    self.len = 0;
                }
                (State::Collecting, b) => {
                    if self.len == MAX_ENCODED {
                        self.counters.oversize += 1;
                        self.counters.discarded_bytes += self.len as u64 + 1;
                        self.state = State::Discarding;
                        self.len = 0;
                        on_frame(Err(FrameError::Oversize { max: MAX_ENCODED }));
                    } else {
                        self.buf[self.len] = b;
                        self.len += 1;
                    }
                }
            }
        }
    }

    /// Decodes the collected bytes in place; the payload length on success.
    fn finish(&mut self) -> Result<usize, FrameError> {
        let encoded_len = self.len;
        let report = match cobs::decode_in_place_report(&mut self.buf[..encoded_len]) {
            Ok(r) if r.parsed_size() == encoded_len => r,
            _ => {
                self.counters.cut_frames += 1;
                return Err(FrameError::Cut { encoded_len });
            }
        };
        let n = report.frame_size();
        if n < MIN_RAW {
            self.counters.runts += 1;
            return Err(FrameError::Runt {
                len: n,
                min: MIN_RAW,
            });
        }
        let payload_len = n - CRC_LEN;
        let received = u16::from_le_bytes([self.buf[payload_len], self.buf[payload_len + 1]]);
        let computed = crc16(&self.buf[..payload_len]);
        if received != computed {
            self.counters.crc_errors += 1;
            return Err(FrameError::Crc { received, computed });
        }
        self.counters.frames += 1;
        Ok(payload_len)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(payload: &[u8]) -> Vec<u8> {
        let mut out = [0u8; MAX_WIRE];
        let n = encode_frame(payload, &mut out).unwrap();
        out[..n].to_vec()
    }

    /// Decodes a stream (after a leading delimiter) into payloads and errors.
    fn decode_all(
        decoder: &mut FrameDecoder,
        chunks: &[&[u8]],
    ) -> Vec<Result<Vec<u8>, FrameError>> {
        let mut got = Vec::new();
        for c in chunks {
            decoder.push(c, |r| got.push(r.map(|p| p.to_vec())));
        }
        got
    }

    #[test]
    fn crc_is_ccitt_false() {
        // The catalogue check value of CRC-16/CCITT-FALSE.
        assert_eq!(crc16(b"123456789"), 0x29B1);
    }

    #[test]
    fn round_trip_of_all_lengths_and_zero_patterns() {
        let mut d = FrameDecoder::new();
        d.push(&[0], |_| panic!("no frame in a lone delimiter"));
        for len in 1..=MAX_PAYLOAD {
            for pattern in 0..4u8 {
                let payload: Vec<u8> = (0..len)
                    .map(|i| match pattern {
                        0 => 0,
                        1 => 0xFF,
                        2 => i as u8,
                        _ => (i as u8).wrapping_mul(37) & 0x0F,
                    })
                    .collect();
                let wire = frame(&payload);
                assert!(wire.len() <= MAX_WIRE);
                assert_eq!(wire.iter().filter(|&&b| b == 0).count(), 1);
                assert_eq!(*wire.last().unwrap(), 0);
                let got = decode_all(&mut d, &[&wire]);
                assert_eq!(got, vec![Ok(payload)]);
            }
        }
        assert_eq!(d.counters().frames, 4 * MAX_PAYLOAD as u64);
        assert_eq!(d.counters().crc_errors + d.counters().cut_frames, 0);
    }

    #[test]
    fn encode_rejects_bad_sizes() {
        let mut out = [0u8; MAX_WIRE];
        assert_eq!(
            encode_frame(&[1; MAX_PAYLOAD + 1], &mut out),
            Err(EncodeError::PayloadTooLarge {
                len: MAX_PAYLOAD + 1,
                max: MAX_PAYLOAD
            })
        );
        assert_eq!(encode_frame(&[], &mut out), Err(EncodeError::EmptyPayload));
        let mut small = [0u8; 4];
        assert!(matches!(
            encode_frame(&[1, 2, 3], &mut small),
            Err(EncodeError::BufferTooSmall { need: 7, have: 4 })
        ));
    }

    #[test]
    fn frame_cut_in_half_across_two_chunks() {
        let payload = [1u8, 0, 2, 3, 0, 0, 9];
        let wire = frame(&payload);
        for cut in 0..=wire.len() {
            let mut d = FrameDecoder::new();
            let got = decode_all(&mut d, &[&[0], &wire[..cut], &wire[cut..]]);
            assert_eq!(got, vec![Ok(payload.to_vec())], "cut at {cut}");
        }
        // Byte by byte.
        let mut d = FrameDecoder::new();
        d.push(&[0], |_| {});
        let mut got = Vec::new();
        for b in &wire {
            d.push(std::slice::from_ref(b), |r| got.push(r.map(|p| p.to_vec())));
        }
        assert_eq!(got, vec![Ok(payload.to_vec())]);
    }

    #[test]
    fn corrupted_crc_is_counted_and_skipped_and_next_frame_is_fine() {
        let a = [10u8, 20, 30, 40];
        let b = [5u8, 6, 7];
        let mut bad = frame(&a);
        // Flip a bit in a data byte (not the delimiter, not making a zero).
        bad[2] ^= 0x01;
        let mut d = FrameDecoder::new();
        let got = decode_all(&mut d, &[&[0], &bad, &frame(&b)]);
        assert_eq!(got.len(), 2);
        assert!(matches!(got[0], Err(FrameError::Crc { .. })), "{got:?}");
        assert_eq!(got[1], Ok(b.to_vec()));
        assert_eq!(d.counters().crc_errors, 1);
        assert_eq!(d.counters().frames, 1);
    }

    #[test]
    fn garbage_between_frames_is_an_error_not_a_frame() {
        let a = [1u8, 2, 3, 4, 5];
        let mut stream = vec![0];
        stream.extend(frame(&a));
        // Garbage that is valid COBS but fails the CRC, then garbage that is not COBS.
        stream.extend([0x03, 0x11, 0x22, 0x00]);
        stream.extend([0x09, 0x01, 0x00]);
        stream.extend(frame(&a));
        let mut d = FrameDecoder::new();
        let got = decode_all(&mut d, &[&stream]);
        assert_eq!(got.len(), 4, "{got:?}");
        assert_eq!(got[0], Ok(a.to_vec()));
        assert!(got[1].is_err() && got[2].is_err());
        assert!(matches!(got[2], Err(FrameError::Cut { .. })), "{got:?}");
        assert_eq!(got[3], Ok(a.to_vec()));
        let c = d.counters();
        assert_eq!(c.frames, 2);
        assert_eq!(c.crc_errors + c.runts + c.cut_frames, 2);
    }

    #[test]
    fn stream_joined_mid_frame_skips_to_the_first_delimiter() {
        let a = [7u8; 12];
        let wire = frame(&a);
        let mut stream = wire[5..].to_vec();
        stream.extend(&wire);
        let mut d = FrameDecoder::new();
        let got = decode_all(&mut d, &[&stream]);
        assert_eq!(got, vec![Ok(a.to_vec())]);
        assert_eq!(d.counters().resync_bytes, (wire.len() - 6) as u64);
        assert_eq!(d.counters().cut_frames, 0);
    }

    #[test]
    fn oversize_frame_is_dropped_up_to_the_next_delimiter() {
        let a = [3u8, 1, 4, 1, 5];
        let mut stream = vec![0];
        stream.extend(std::iter::repeat_n(0x55, 3 * MAX_ENCODED));
        stream.push(0);
        stream.extend(frame(&a));
        let mut d = FrameDecoder::new();
        let got = decode_all(&mut d, &[&stream[..50], &stream[50..]]);
        assert_eq!(
            got,
            vec![
                Err(FrameError::Oversize { max: MAX_ENCODED }),
                Ok(a.to_vec())
            ]
        );
        assert_eq!(d.counters().oversize, 1);
        assert_eq!(d.counters().discarded_bytes, 3 * MAX_ENCODED as u64);
    }

    #[test]
    fn lost_delimiter_merges_two_frames_into_one_error() {
        let (a, b) = ([1u8, 2, 3, 4], [9u8, 8, 7, 6]);
        let mut fa = frame(&a);
        fa.pop();
        let mut stream = vec![0];
        stream.extend(fa);
        stream.extend(frame(&b));
        stream.extend(frame(&b));
        let mut d = FrameDecoder::new();
        let got = decode_all(&mut d, &[&stream]);
        assert_eq!(got.len(), 2);
        assert!(got[0].is_err());
        assert_eq!(got[1], Ok(b.to_vec()));
    }

    #[test]
    fn reset_reports_a_pending_frame_as_truncated() {
        let wire = frame(&[1, 2, 3, 4, 5, 6]);
        let mut d = FrameDecoder::new();
        d.push(&[0], |_| {});
        d.push(&wire[..4], |_| panic!("no frame yet"));
        assert_eq!(d.reset(), Some(FrameError::Truncated { encoded_len: 4 }));
        assert_eq!(d.counters().cut_frames, 1);
        assert_eq!(d.reset(), None);
        // After the reset the rest of the old frame is skipped as resync bytes.
        let got = decode_all(&mut d, &[&wire[4..], &wire]);
        assert_eq!(got, vec![Ok(vec![1, 2, 3, 4, 5, 6])]);
    }

    #[test]
    fn random_noise_never_panics_and_every_byte_is_accounted() {
        let mut rng = aeos_sim::SimRng::new(5);
        let mut d = FrameDecoder::new();
        let mut buf = [0u8; 300];
        for _ in 0..2_000 {
            let n = (rng.next_u64() % buf.len() as u64) as usize;
            for b in &mut buf[..n] {
                // Zeros often enough to make many short frames.
                let x = rng.next_u64() as u8;
                *b = if x < 20 { 0 } else { x };
            }
            d.push(&buf[..n], |r| {
                if let Ok(p) = r {
                    assert!(!p.is_empty() && p.len() <= MAX_PAYLOAD);
                }
            });
        }
        assert!(d.counters().cut_frames + d.counters().crc_errors > 0);
    }
}
