//! The frame of the copy transport: an 8-byte header (payload length, then a marker, both
//! little-endian `u32`) followed by the payload, the message cut after its used bytes; and
//! sending and reading one whole frame (`aeos bench transport` frames its copy side so too).

use std::io;
use std::os::fd::RawFd;
use std::time::Instant;

use super::sys;

/// Bytes before the payload.
pub const HEADER_LEN: usize = 8;

/// Second word of every header: a stream that lost its place fails the next check.
const MARKER: u32 = 0xAE05_F4A3;

/// The header of a frame of `payload_len` bytes.
pub fn header(payload_len: usize) -> [u8; HEADER_LEN] {
    let mut h = [0u8; HEADER_LEN];
    h[..4].copy_from_slice(&(payload_len as u32).to_le_bytes());
    h[4..].copy_from_slice(&MARKER.to_le_bytes());
    h
}

/// Why a header was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("frame header without its marker (the stream lost its place)")]
    NoMarker,
    #[error("frame of {len} bytes, more than the {max} of the message type")]
    TooLong { len: usize, max: usize },
}

/// The payload length of a header, at most `max`.
pub fn parse_header(h: &[u8; HEADER_LEN], max: usize) -> Result<usize, FrameError> {
    let word = |i: usize| u32::from_le_bytes([h[i], h[i + 1], h[i + 2], h[i + 3]]);
    if word(4) != MARKER {
        return Err(FrameError::NoMarker);
    }
    let len = word(0) as usize;
    if len > max {
        return Err(FrameError::TooLong { len, max });
    }
    Ok(len)
}

/// Why a frame was not sent whole.
#[derive(Debug)]
pub struct SendFailure {
    /// Bytes of the frame (header included) that did go out: the stream is usable again
    /// only if none did.
    pub written: usize,
    /// `TimedOut` when the deadline passed, else the socket's error (`BrokenPipe` for a
    /// peer that has gone).
    pub error: io::Error,
}

/// Sends one frame of `payload` on the stream socket `fd`: header and payload in gathered
/// non-blocking sends, waiting for room in between until `deadline`. Never raises SIGPIPE.
pub fn send_frame(fd: RawFd, payload: &[u8], deadline: Instant) -> Result<(), SendFailure> {
    let header = header(payload.len());
    let parts: [&[u8]; 2] = [&header, payload];
    let total = HEADER_LEN + payload.len();
    let mut written = 0;
    while written < total {
        match sys::send_from(fd, parts, written) {
            Ok(n) => written += n,
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                let left = deadline.saturating_duration_since(Instant::now());
                let writable = !left.is_zero()
                    && sys::wait_writable(fd, left)
                        .map_err(|error| SendFailure { written, error })?;
                if !writable {
                    return Err(SendFailure {
                        written,
                        error: io::ErrorKind::TimedOut.into(),
                    });
                }
            }
            Err(error) => return Err(SendFailure { written, error }),
        }
    }
    Ok(())
}

/// Reads one whole frame from a blocking stream into the start of `buffer` (the rest is left
/// as it was); returns the payload length. A bad header is `InvalidData`.
pub fn read_frame(stream: &mut impl io::Read, buffer: &mut [u8]) -> io::Result<usize> {
    let mut h = [0u8; HEADER_LEN];
    stream.read_exact(&mut h)?;
    let len = parse_header(&h, buffer.len())
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
    stream.read_exact(&mut buffer[..len])?;
    Ok(len)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_round_trips_and_bad_ones_are_refused() {
        assert_eq!(parse_header(&header(576_128), 576_128), Ok(576_128));
        assert_eq!(parse_header(&header(0), 10), Ok(0));
        assert_eq!(
            parse_header(&header(11), 10),
            Err(FrameError::TooLong { len: 11, max: 10 })
        );
        let mut bad = header(5);
        bad[7] ^= 1;
        assert_eq!(parse_header(&bad, 10), Err(FrameError::NoMarker));
    }

    #[test]
    fn a_frame_larger_than_the_socket_buffer_arrives_whole() {
        use std::os::fd::AsRawFd;
        use std::os::unix::net::UnixStream;
        use std::time::Duration;

        let (a, mut b) = UnixStream::pair().expect("pair");
        let payload: Vec<u8> = (0..3_000_000u32).map(|i| (i % 251) as u8).collect();
        let sender = {
            let payload = payload.clone();
            std::thread::spawn(move || {
                let deadline = Instant::now() + Duration::from_secs(10);
                send_frame(a.as_raw_fd(), &payload, deadline).map_err(|f| f.error.kind())?;
                send_frame(a.as_raw_fd(), &payload[..3], deadline).map_err(|f| f.error.kind())
            })
        };
        let mut buffer = vec![0u8; payload.len()];
        assert_eq!(
            read_frame(&mut b, &mut buffer).expect("read"),
            payload.len()
        );
        assert!(buffer == payload);
        assert_eq!(read_frame(&mut b, &mut buffer).expect("read"), 3);
        assert_eq!(sender.join().expect("sender"), Ok(()));
        // Too long for the buffer: refused, not overrun.
        let (c, mut d) = UnixStream::pair().expect("pair");
        let deadline = Instant::now() + Duration::from_secs(1);
        send_frame(c.as_raw_fd(), &[1, 2, 3], deadline).expect("send");
        let err = read_frame(&mut d, &mut [0u8; 2]).expect_err("too long");
        assert_eq!(err.kind(), io::ErrorKind::InvalidData);
    }
}
