use std::time::Duration;

use aeos_bus::{
    monotonic_ns, Bus, BusError, Publisher, ServiceCounters, StatusReporter, Subscriber, Wake,
};
use aeos_ingest::{Ingest, IngestConfig};
use aeos_types::{Encoder, Imu, LidarPacket, LidarScan, RawEncoder, RawImu, Stage};

use crate::services::error_log::ErrorLog;

/// With no encoder sample for this long, packets are taken without waiting for it and
/// waiting scans go out with held rotor angles.
const ENCODER_SILENCE: Duration = Duration::from_millis(500);

/// Time the publishers stay up after the last messages at shutdown.
const SHUTDOWN_LINGER: Duration = Duration::from_millis(300);

/// The ingest process: `sensor/*` in, `lidar/scan`, `imu`, `encoder` out.
///
/// Packets are taken only up to one scan period past the newest encoder sample, so that a
/// scan always finds the encoder samples that cover it, however the three topics' messages
/// interleave on arrival: the scans are then the same as the lockstep core's.
pub fn run(bus: &Bus, config: IngestConfig) -> anyhow::Result<()> {
    let scan_period_ns = config.scan_period_ns;
    let inputs = Inputs {
        packets: bus.subscriber::<LidarPacket>()?,
        imu: bus.subscriber::<RawImu>()?,
        encoder: bus.subscriber::<RawEncoder>()?,
    };
    let mut stage = IngestShell {
        ingest: Ingest::new(config)?,
        scans: bus.publisher::<LidarScan>()?,
        imu: bus.publisher::<Imu>()?,
        encoder: bus.publisher::<Encoder>()?,
        errors: ErrorLog::default(),
        newest_encoder_ns: None,
        last_encoder_wall_ns: monotonic_ns(),
    };
    let waiter = bus.waiter()?;
    let _attached = [
        waiter.attach(&inputs.packets)?,
        waiter.attach(&inputs.imu)?,
        waiter.attach(&inputs.encoder)?,
    ];
    let mut status = StatusReporter::new(bus, "ingest", Duration::from_secs(1))?;
    tracing::info!("ingest: running");

    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        loop {
            let taken = stage.take_encoder(&inputs.encoder)? + stage.take_imu(&inputs.imu)?;
            let encoder_silent = monotonic_ns().saturating_sub(stage.last_encoder_wall_ns)
                > ENCODER_SILENCE.as_nanos() as u64;
            let limit_ns = match stage.newest_encoder_ns {
                Some(newest) if !encoder_silent => newest + scan_period_ns,
                _ => u64::MAX,
            };
            let (packets, held_back) = stage.take_packets_until(&inputs.packets, limit_ns)?;
            if !held_back || taken + packets == 0 {
                break;
            }
        }
        let stopping = wake == Wake::Stop;
        if stopping {
            stage.ingest.finish();
        } else if stage.ingest.pending_scans() > 0
            && monotonic_ns().saturating_sub(stage.last_encoder_wall_ns)
                > ENCODER_SILENCE.as_nanos() as u64
        {
            tracing::warn!(
                "ingest: no encoder sample for {ENCODER_SILENCE:?}; releasing scans with held rotor angles"
            );
            stage.ingest.release_pending();
        }
        stage.publish_ready_scans()?;
        let counters = stage.counters(&inputs);
        if stopping {
            status.report(&counters);
            // Subscribers that wake late still map our shared memory and take the last scans.
            std::thread::sleep(SHUTDOWN_LINGER);
            tracing::info!(
                "ingest: stopped ({} scans out, {} bad inputs)",
                stage.scans.stats().sent,
                stage.errors.count()
            );
            return Ok(());
        }
        status.maybe_report(&counters);
    }
}

struct Inputs {
    packets: Subscriber<LidarPacket>,
    imu: Subscriber<RawImu>,
    encoder: Subscriber<RawEncoder>,
}

struct IngestShell {
    ingest: Ingest,
    scans: Publisher<LidarScan>,
    imu: Publisher<Imu>,
    encoder: Publisher<Encoder>,
    errors: ErrorLog,
    newest_encoder_ns: Option<u64>,
    last_encoder_wall_ns: u64,
}

impl IngestShell {
    fn take_encoder(&mut self, input: &Subscriber<RawEncoder>) -> Result<usize, BusError> {
        let mut failure = None;
        let count = input.drain(|raw| {
            let sent = self.encoder.loan_zeroed().and_then(|mut out| {
                match self.ingest.push_encoder(raw, &mut out) {
                    Ok(()) => {
                        self.newest_encoder_ns = Some(raw.time_ns);
                        out.trace.stamp(Stage::Ingest, monotonic_ns());
                        out.send().map(|_| ())
                    }
                    Err(e) => {
                        self.errors.report("sensor/encoder", &e);
                        Ok(())
                    }
                }
            });
            if let Err(e) = sent {
                failure.get_or_insert(e);
            }
        })?;
        if count > 0 {
            self.last_encoder_wall_ns = monotonic_ns();
        }
        failure.map_or(Ok(count), Err)
    }

    fn take_imu(&mut self, input: &Subscriber<RawImu>) -> Result<usize, BusError> {
        let mut failure = None;
        let count = input.drain(|raw| {
            let sent = self.imu.loan_zeroed().and_then(|mut out| {
                match self.ingest.push_imu(raw, &mut out) {
                    Ok(()) => {
                        out.trace.stamp(Stage::Ingest, monotonic_ns());
                        out.send().map(|_| ())
                    }
                    Err(e) => {
                        self.errors.report("sensor/imu", &e);
                        Ok(())
                    }
                }
            });
            if let Err(e) = sent {
                failure.get_or_insert(e);
            }
        })?;
        failure.map_or(Ok(count), Err)
    }

    /// Takes packets until one starts after `limit_ns` (it is still taken) or none are left;
    /// returns how many, and whether packets may be left waiting.
    fn take_packets_until(
        &mut self,
        input: &Subscriber<LidarPacket>,
        limit_ns: u64,
    ) -> Result<(usize, bool), BusError> {
        input.clear_wakeups();
        let mut count = 0;
        loop {
            let mut packet_ns = 0;
            let got = input.receive_one(|packet| {
                packet_ns = packet.time_ns;
                if let Err(e) = self.ingest.push_packet(packet) {
                    self.errors.report("sensor/lidar", &e);
                }
            })?;
            if !got {
                return Ok((count, false));
            }
            count += 1;
            self.publish_ready_scans()?;
            if packet_ns > limit_ns {
                return Ok((count, true));
            }
        }
    }

    /// Takes every scan the core has ready, each written straight into a zeroed loan.
    fn publish_ready_scans(&mut self) -> Result<(), BusError> {
        while self.ingest.scan_ready() {
            let mut out = self.scans.loan_zeroed()?;
            if !self.ingest.take_scan(&mut out) {
                break;
            }
            out.trace.stamp(Stage::Ingest, monotonic_ns());
            out.send()?;
        }
        Ok(())
    }

    fn counters(&self, inputs: &Inputs) -> ServiceCounters {
        let (p, i, e) = (
            inputs.packets.stats(),
            inputs.imu.stats(),
            inputs.encoder.stats(),
        );
        let (s, m, n) = (self.scans.stats(), self.imu.stats(), self.encoder.stats());
        ServiceCounters {
            messages_in: p.received + i.received + e.received,
            messages_out: s.sent + m.sent + n.sent,
            drops: s.dropped + m.dropped + n.dropped,
            sequence_gaps: p.gaps + i.gaps + e.gaps,
            input_errors: self.errors.count(),
        }
    }
}
