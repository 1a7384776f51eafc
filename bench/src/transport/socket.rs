//! The copy transport, both sides: a Unix domain stream socket, framed as the bus's copy
//! transport frames it.

use std::fs;
use std::io::{self, Read};
use std::os::fd::AsRawFd;
use std::os::unix::net::{UnixListener, UnixStream};
use std::process::Child;
use std::time::{Duration, Instant};

use aeos_bus::monotonic_ns;
use aeos_bus::uds::frame;
use aeos_types::{LidarScan, Message, Stage};
use hdrhistogram::Histogram;

use super::error::socket_error;
use super::payload::fill_scan;
use super::peer_args::PeerArgs;
use super::peer_process::Peer;
use super::recorder::Recorder;
use super::remove_on_drop::RemoveOnDrop;
use super::results::{read_results, results_path, PeerOutcome};
use super::run::paced_send;
use super::{BenchError, HopBenchConfig, Transport, WakeMode};
use super::{EXIT_TIMEOUT, HANDSHAKE_TIMEOUT, IDLE_TIMEOUT, POLL_CHECK_EVERY};

/// Sends the run's messages to a peer process as frames on a Unix stream socket; returns
/// their latencies.
pub(super) fn measure(
    config: &HopBenchConfig,
    wake: WakeMode,
    spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
    tag: &str,
    scratch: &std::path::Path,
) -> Result<Histogram<u64>, BenchError> {
    const T: Transport = Transport::Socket;
    let out = results_path(scratch, tag, T);
    let _remove_results = RemoveOnDrop(out.clone());
    let path = scratch.join(format!("{tag}.sock"));
    let _ = fs::remove_file(&path);
    let listener = UnixListener::bind(&path).map_err(socket_error("bind", &path))?;
    let _remove_socket = RemoveOnDrop(path.clone());
    listener
        .set_nonblocking(true)
        .map_err(socket_error("configure", &path))?;
    let mut args = PeerArgs::new(T, wake, config, out.clone());
    args.socket = Some(path.clone());
    let mut peer = Peer::spawn(spawn_peer, &args)?;

    let start = Instant::now();
    let stream = loop {
        match listener.accept() {
            Ok((stream, _)) => break stream,
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                peer.check_alive("connected")?;
                if start.elapsed() > HANDSHAKE_TIMEOUT {
                    return Err(peer.timeout("connect to the socket", HANDSHAKE_TIMEOUT));
                }
                std::thread::sleep(Duration::from_millis(1));
            }
            Err(e) => return Err(socket_error("accept on", &path)(e)),
        }
    };
    stream
        .set_nonblocking(false)
        .and_then(|()| stream.set_write_timeout(Some(IDLE_TIMEOUT)))
        .map_err(socket_error("configure", &path))?;

    let mut buffer: Box<LidarScan> = bytemuck::zeroed_box();
    let points = config.points;
    paced_send(config, &mut peer, |seq, peer| {
        fill_scan(&mut buffer, seq, points);
        buffer.trace.stamp(Stage::Source, monotonic_ns());
        let used = &bytemuck::bytes_of(&*buffer)[..buffer.used_len()];
        let deadline = Instant::now() + IDLE_TIMEOUT;
        frame::send_frame(stream.as_raw_fd(), used, deadline).map_err(|f| {
            match peer.check_alive("received every message") {
                Err(exited) => exited,
                Ok(()) => socket_error("write to", &path)(f.error),
            }
        })
    })?;
    peer.wait_success(EXIT_TIMEOUT, || Ok(()))?;
    drop(stream);
    let outcome = read_results(T, &out)?;
    if outcome.latencies.len() as u64 != args.messages {
        return Err(BenchError::Results {
            transport: T,
            path: out.clone(),
            reason: format!(
                "the peer measured {} of {} messages on a reliable stream",
                outcome.latencies.len(),
                args.messages
            ),
        });
    }
    outcome.histogram(T)
}

/// The peer side: connects and records every frame.
pub(super) fn receive(args: &PeerArgs) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::Socket;
    let path = args.socket.clone().unwrap_or_default();
    let mut stream = UnixStream::connect(&path).map_err(socket_error("connect to", &path))?;
    match args.wake {
        WakeMode::Event => stream.set_read_timeout(Some(IDLE_TIMEOUT)),
        WakeMode::Poll => stream.set_nonblocking(true),
    }
    .map_err(socket_error("configure", &path))?;
    let mut buffer: Box<LidarScan> = bytemuck::zeroed_box();
    let mut recorder = Recorder::new(args);
    while !recorder.is_done() {
        let bytes = bytemuck::bytes_of_mut(&mut *buffer);
        let read = match args.wake {
            WakeMode::Event => frame::read_frame(&mut stream, bytes),
            WakeMode::Poll => read_frame_polling(&mut stream, bytes, IDLE_TIMEOUT),
        };
        match read {
            Ok(_) => {}
            Err(e)
                if matches!(
                    e.kind(),
                    io::ErrorKind::WouldBlock | io::ErrorKind::TimedOut
                ) =>
            {
                return Err(BenchError::Timeout {
                    transport: T,
                    what: format!("reading message seq {}", recorder.next_seq()),
                    timeout: IDLE_TIMEOUT,
                });
            }
            Err(e) => {
                return Err(socket_error("read from", &path)(io::Error::new(
                    e.kind(),
                    format!("{e} (after {} messages)", recorder.received()),
                )))
            }
        }
        recorder.on_message(&buffer)?;
    }
    Ok(recorder.finish())
}

/// [`frame::read_frame`] on a non-blocking stream: spins on `read` until the whole frame is
/// in `buffer`. `TimedOut` when no byte has come for `idle`.
fn read_frame_polling(
    stream: &mut UnixStream,
    buffer: &mut [u8],
    idle: Duration,
) -> io::Result<usize> {
    let mut h = [0u8; frame::HEADER_LEN];
    read_exact_polling(stream, &mut h, idle)?;
    let len = frame::parse_header(&h, buffer.len())
        .map_err(|e| io::Error::new(io::ErrorKind::InvalidData, e))?;
    read_exact_polling(stream, &mut buffer[..len], idle)?;
    Ok(len)
}

fn read_exact_polling(
    stream: &mut UnixStream,
    mut buf: &mut [u8],
    idle: Duration,
) -> io::Result<()> {
    let mut last_progress = Instant::now();
    let mut idle_spins: u32 = 0;
    while !buf.is_empty() {
        match stream.read(buf) {
            Ok(0) => return Err(io::ErrorKind::UnexpectedEof.into()),
            Ok(n) => {
                buf = &mut buf[n..];
                idle_spins = 0;
                last_progress = Instant::now();
            }
            Err(e) if e.kind() == io::ErrorKind::WouldBlock => {
                idle_spins = idle_spins.wrapping_add(1);
                if idle_spins.is_multiple_of(POLL_CHECK_EVERY) && last_progress.elapsed() > idle {
                    return Err(io::ErrorKind::TimedOut.into());
                }
                std::hint::spin_loop();
            }
            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
            Err(e) => return Err(e),
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use aeos_types::SCAN_MAX_POINTS;

    use super::*;
    use crate::transport::payload::check_scan;

    #[test]
    fn a_polling_socket_read_gets_a_frame_sent_in_pieces() {
        let (a, mut b) = UnixStream::pair().expect("pair");
        let still_open = a.try_clone().expect("clone");
        b.set_nonblocking(true).expect("nonblocking");
        let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
        fill_scan(&mut scan, 7, SCAN_MAX_POINTS);
        scan.trace.stamp(Stage::Source, 1);
        let sent = bytemuck::bytes_of(&*scan).to_vec();
        let sender = std::thread::spawn(move || {
            let deadline = Instant::now() + Duration::from_secs(10);
            frame::send_frame(a.as_raw_fd(), &sent, deadline).map_err(|f| f.error.kind())
        });
        let mut got: Box<LidarScan> = bytemuck::zeroed_box();
        let len = read_frame_polling(
            &mut b,
            bytemuck::bytes_of_mut(&mut *got),
            Duration::from_secs(10),
        )
        .expect("read");
        assert_eq!(sender.join().expect("sender"), Ok(()));
        assert_eq!(len, size_of::<LidarScan>());
        assert!(*got == *scan);
        check_scan(&got, SCAN_MAX_POINTS).expect("valid");
        // Nothing more is coming: a short idle limit ends the spin.
        let err = read_frame_polling(
            &mut b,
            bytemuck::bytes_of_mut(&mut *got),
            Duration::from_millis(20),
        )
        .expect_err("nothing sent");
        assert_eq!(err.kind(), io::ErrorKind::TimedOut);
        // The sender gone: the end of the stream, not a spin forever.
        drop(still_open);
        let err = read_frame_polling(
            &mut b,
            bytemuck::bytes_of_mut(&mut *got),
            Duration::from_secs(10),
        )
        .expect_err("closed");
        assert_eq!(err.kind(), io::ErrorKind::UnexpectedEof);
    }
}
