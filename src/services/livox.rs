//! `aeos service livox`: the Mid-360 on Ethernet. Configures the sensor when `[livox]
//! lidar_ip` is set, then turns its point-cloud and IMU datagrams into `sensor/lidar` and
//! `sensor/imu` with the sensor's timestamps. Datagrams that arrive together go out as one
//! packet; a bad one is counted by kind and skipped.

use std::net::{SocketAddrV4, UdpSocket};
use std::os::fd::AsRawFd;
use std::time::Duration;

use aeos_bus::{monotonic_ns, Bus, Publisher, ServiceCounters, StatusReporter};
use aeos_livox::configure::{configure, settings_of};
use aeos_livox::decoder::Append;
use aeos_livox::socket::{bind_udp, ReceiveBuffer};
use aeos_livox::{LivoxConfig, Mid360Decoder};
use aeos_types::{LidarPacket, RawImu, Stage};
use anyhow::Context;

/// Largest datagram a Mid-360 sends (96 points of 14 bytes and the header), with room.
const DATAGRAM_CAPACITY: usize = 2048;

pub fn run(bus: &Bus, config: LivoxConfig) -> anyhow::Result<()> {
    config.validate()?;
    let bind = |port| SocketAddrV4::new(config.bind_ip, port);
    let (points, points_buffer) =
        bind_udp(bind(config.point_data_port), config.receive_buffer_bytes)?;
    let (imu, imu_buffer) = bind_udp(bind(config.imu_data_port), config.receive_buffer_bytes)?;
    for (stream, buffer) in [("point-cloud", points_buffer), ("IMU", imu_buffer)] {
        report_buffer(stream, buffer);
    }
    if let Some(lidar_ip) = config.lidar_ip {
        let lidar = SocketAddrV4::new(lidar_ip, config.lidar_command_port);
        let commands = UdpSocket::bind(bind(config.command_port))
            .with_context(|| format!("livox: command socket on port {}", config.command_port))?;
        match configure(
            &commands,
            lidar,
            &settings_of(&config),
            Duration::from_millis(config.command_timeout_ms),
            config.command_attempts,
        ) {
            Ok(()) => tracing::info!(
                "livox: {lidar} configured ({:?}, IMU on, normal mode)",
                config.data_type
            ),
            Err(e) => tracing::error!("livox: {e}; listening anyway, in case it is already set up"),
        }
    }
    let mut driver = Driver {
        decoder: Mid360Decoder::new(config.check_crc, config.sensor_id),
        packets: bus.publisher::<LidarPacket>()?,
        imu_out: bus.publisher::<RawImu>()?,
        datagram: vec![0; DATAGRAM_CAPACITY],
        latency: hdrhistogram::Histogram::new_with_bounds(1, 10_000_000_000, 3)?,
        sequence: 0,
    };
    let mut status = StatusReporter::new(bus, "livox", Duration::from_secs(1))?;
    tracing::info!(
        "livox: listening on {} (points) and {} (IMU)",
        bind(config.point_data_port),
        bind(config.imu_data_port)
    );
    points.set_nonblocking(true)?;
    imu.set_nonblocking(true)?;
    while !bus.termination_requested() {
        let [points_ready, imu_ready] = wait_readable([&points, &imu], 100)?;
        if imu_ready {
            driver.drain_imu(&imu)?;
        }
        if points_ready {
            driver.drain_points(&points)?;
        }
        status.maybe_report(&driver.counters());
    }
    status.report(&driver.counters());
    std::thread::sleep(crate::services::SHUTDOWN_LINGER);
    let [point_grams, imu_grams] = driver.decoder.decoded();
    tracing::info!(
        "livox: stopped ({point_grams} point-cloud and {imu_grams} IMU datagrams, {} packets out; \
         skipped: {}; receive-to-publish p50 {:.1} us, p99 {:.1} us; timestamps {})",
        driver.packets.stats().sent,
        driver.decoder.counters().summary(),
        driver.latency.value_at_quantile(0.5) as f64 / 1e3,
        driver.latency.value_at_quantile(0.99) as f64 / 1e3,
        driver
            .decoder
            .timestamp_type()
            .map_or("never seen", |t| t.name()),
    );
    Ok(())
}

struct Driver {
    decoder: Mid360Decoder,
    packets: Publisher<LidarPacket>,
    imu_out: Publisher<RawImu>,
    datagram: Vec<u8>,
    /// From the first datagram of a packet leaving the socket to the packet's publication.
    latency: hdrhistogram::Histogram<u64>,
    sequence: u64,
}

impl Driver {
    fn counters(&self) -> ServiceCounters {
        let [points, imu] = self.decoder.decoded();
        let faults = self.decoder.counters();
        ServiceCounters {
            messages_in: points + imu,
            messages_out: self.packets.stats().sent + self.imu_out.stats().sent,
            drops: self.packets.stats().dropped + self.imu_out.stats().dropped,
            sequence_gaps: faults.lost_packets,
            input_errors: faults.skipped_total(),
        }
    }

    /// Every datagram waiting on the point-cloud socket, into as few packets as fit.
    fn drain_points(&mut self, socket: &UdpSocket) -> anyhow::Result<()> {
        let Driver {
            decoder,
            packets,
            datagram,
            latency,
            sequence,
            ..
        } = self;
        let mut sent = Sent { latency, sequence };
        let mut loan = packets.loan_zeroed()?;
        let mut first_received = 0;
        loop {
            let Some(len) = receive(socket, datagram)? else {
                break;
            };
            let received = monotonic_ns();
            let datagram = &datagram[..len];
            match decoder.append_points(datagram, &mut loan) {
                Ok(Append::Added(_)) if first_received == 0 => first_received = received,
                Ok(Append::Added(_)) | Err(_) => {}
                Ok(Append::Full) => {
                    sent.send(loan, first_received)?;
                    loan = packets.loan_zeroed()?;
                    first_received = received;
                    if decoder.append_points(datagram, &mut loan).is_err() {
                        first_received = 0;
                    }
                }
            }
        }
        if loan.len > 0 {
            sent.send(loan, first_received)?;
        }
        Ok(())
    }

    fn drain_imu(&mut self, socket: &UdpSocket) -> anyhow::Result<()> {
        let mut sample: RawImu = bytemuck::Zeroable::zeroed();
        while let Some(len) = receive(socket, &mut self.datagram)? {
            let received = monotonic_ns();
            if self
                .decoder
                .decode_imu(&self.datagram[..len], &mut sample)
                .is_ok()
            {
                sample.trace = bytemuck::Zeroable::zeroed();
                sample.trace.origin_time_ns = sample.time_ns;
                sample.trace.stamp(Stage::Source, received);
                self.imu_out.publish_copy(&sample)?;
            }
        }
        Ok(())
    }
}

struct Sent<'a> {
    latency: &'a mut hdrhistogram::Histogram<u64>,
    sequence: &'a mut u64,
}

impl Sent<'_> {
    fn send(
        &mut self,
        mut loan: aeos_bus::Loan<'_, LidarPacket>,
        received: u64,
    ) -> anyhow::Result<()> {
        loan.trace.origin_time_ns = loan.time_ns;
        loan.trace.seq = *self.sequence;
        *self.sequence += 1;
        loan.trace.stamp(Stage::Source, received);
        loan.send()?;
        let _ = self
            .latency
            .record(monotonic_ns().saturating_sub(received).max(1));
        Ok(())
    }
}

/// One datagram, or `None` when none is waiting. A datagram larger than the buffer is cut
/// by the kernel and then refused by its length field.
fn receive(socket: &UdpSocket, buffer: &mut [u8]) -> anyhow::Result<Option<usize>> {
    match socket.recv(buffer) {
        Ok(len) => Ok(Some(len)),
        Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => Ok(None),
        Err(e) if e.kind() == std::io::ErrorKind::Interrupted => Ok(None),
        // A port-unreachable error from an earlier send on a connected socket: not ours.
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused => Ok(None),
        Err(e) => Err(e).context("livox: receiving a datagram"),
    }
}

/// Waits up to `timeout_ms` for either socket to have a datagram.
fn wait_readable(sockets: [&UdpSocket; 2], timeout_ms: i32) -> anyhow::Result<[bool; 2]> {
    let mut fds = sockets.map(|s| libc::pollfd {
        fd: s.as_raw_fd(),
        events: libc::POLLIN,
        revents: 0,
    });
    // SAFETY: `fds` is a valid array of two pollfd that outlives the call.
    let ready = unsafe { libc::poll(fds.as_mut_ptr(), fds.len() as libc::nfds_t, timeout_ms) };
    if ready < 0 {
        let error = std::io::Error::last_os_error();
        if error.kind() == std::io::ErrorKind::Interrupted {
            return Ok([false; 2]);
        }
        return Err(error).context("livox: waiting on the sockets");
    }
    Ok(fds.map(|fd| fd.revents & libc::POLLIN != 0))
}

fn report_buffer(stream: &str, buffer: ReceiveBuffer) {
    if buffer.is_short() {
        tracing::warn!(
            "livox: {stream} receive buffer is {} bytes, {} asked: the kernel's net.core.rmem_max is {}; \
             raise it with `sysctl -w net.core.rmem_max={}` (and see `aeos doctor`)",
            buffer.granted,
            buffer.asked,
            buffer.kernel_max.map_or("unknown".to_string(), |m| m.to_string()),
            buffer.asked
        );
    } else {
        tracing::info!("livox: {stream} receive buffer {} bytes", buffer.granted);
    }
}
