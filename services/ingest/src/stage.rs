//! The ingest stage: `sensor/lidar`, `sensor/imu` and `sensor/encoder` in; `lidar/scan`
//! (0..n per packet), `imu` and `encoder` out. Lockstep calls the `take_*` methods in
//! sensor-time order; a process takes its inputs in the order of [`IngestStage::turn`].

use aeos_types::{
    Clock, Encoder, Imu, Inbox, Inboxes, InputErrors, LidarPacket, LidarScan, Message, Outbox,
    Outboxes, PipelineStage, RawEncoder, RawImu, Stage,
};

use crate::encoder_watch::{EncoderWatch, ENCODER_SILENCE};
use crate::{Ingest, IngestConfig, IngestError};

pub struct IngestStage {
    ingest: Ingest,
    encoder: EncoderWatch,
}

impl IngestStage {
    /// Encoder silence counts from `clock`'s now.
    pub fn new(config: IngestConfig, clock: &dyn Clock) -> Result<Self, IngestError> {
        Ok(Self {
            ingest: Ingest::new(config)?,
            encoder: EncoderWatch::new(clock.now_ns()),
        })
    }

    /// The normalised sample, stamped, into `out`; on error nothing is sent.
    pub fn take_encoder(
        &mut self,
        raw: &RawEncoder,
        out: &mut dyn Outbox<Encoder>,
        clock: &dyn Clock,
    ) -> Result<(), IngestError> {
        let mut result = Ok(());
        out.send_with(
            &mut |encoder| match self.ingest.push_encoder(raw, encoder) {
                Ok(()) => {
                    self.encoder.sample(raw.time_ns);
                    encoder.trace.stamp(Stage::Ingest, clock.now_ns());
                    true
                }
                Err(e) => {
                    result = Err(e);
                    false
                }
            },
        );
        result
    }

    /// The normalised sample, stamped, into `out`; on error nothing is sent.
    pub fn take_imu(
        &mut self,
        raw: &RawImu,
        out: &mut dyn Outbox<Imu>,
        clock: &dyn Clock,
    ) -> Result<(), IngestError> {
        let mut result = Ok(());
        out.send_with(&mut |imu| match self.ingest.push_imu(raw, imu) {
            Ok(()) => {
                imu.trace.stamp(Stage::Ingest, clock.now_ns());
                true
            }
            Err(e) => {
                result = Err(e);
                false
            }
        });
        result
    }

    /// Sorts the packet's points into scans; [`IngestStage::send_ready_scans`] takes the
    /// scans it completes.
    pub fn push_packet(&mut self, packet: &LidarPacket) -> Result<(), IngestError> {
        self.ingest.push_packet(packet)
    }

    /// Every scan the core has ready, each written straight into a zeroed buffer of `out`.
    pub fn send_ready_scans(&mut self, out: &mut dyn Outbox<LidarScan>, clock: &dyn Clock) {
        while self.ingest.scan_ready() {
            let sent = out.send_with(&mut |scan| {
                let taken = self.ingest.take_scan(scan);
                if taken {
                    scan.trace.stamp(Stage::Ingest, clock.now_ns());
                }
                taken
            });
            if !sent {
                break;
            }
        }
    }

    /// The end of the stream: the scan being assembled and those waiting for encoder
    /// coverage go out.
    pub fn end_of_stream(&mut self, out: &mut dyn Outbox<LidarScan>, clock: &dyn Clock) {
        self.ingest.finish();
        self.send_ready_scans(out, clock);
    }

    fn take_encoders(
        &mut self,
        input: &mut dyn Inbox<RawEncoder>,
        out: &mut dyn Outbox<Encoder>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) -> usize {
        let count = input.drain(&mut |raw| {
            if let Err(e) = self.take_encoder(raw, out, clock) {
                errors.report(RawEncoder::TOPIC, &e);
            }
        });
        if count > 0 {
            self.encoder.heard(clock.now_ns());
        }
        count
    }

    fn take_imus(
        &mut self,
        input: &mut dyn Inbox<RawImu>,
        out: &mut dyn Outbox<Imu>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) -> usize {
        input.drain(&mut |raw| {
            if let Err(e) = self.take_imu(raw, out, clock) {
                errors.report(RawImu::TOPIC, &e);
            }
        })
    }

    /// Takes packets until one starts after `limit_ns` (it is still taken) or none are left;
    /// returns how many, and whether packets may be left waiting.
    fn take_packets_until(
        &mut self,
        input: &mut dyn Inbox<LidarPacket>,
        out: &mut dyn Outbox<LidarScan>,
        limit_ns: u64,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) -> (usize, bool) {
        input.clear_wakeups();
        let mut count = 0;
        loop {
            let mut packet_ns = 0;
            let got = input.take_one(&mut |packet| {
                packet_ns = packet.time_ns;
                if let Err(e) = self.push_packet(packet) {
                    errors.report(LidarPacket::TOPIC, &e);
                }
            });
            if !got {
                return (count, false);
            }
            count += 1;
            self.send_ready_scans(out, clock);
            if packet_ns > limit_ns {
                return (count, true);
            }
        }
    }
}

impl PipelineStage for IngestStage {
    const NAME: &'static str = "ingest";
    type Inputs = (LidarPacket, RawImu, RawEncoder);
    type Outputs = (LidarScan, Imu, Encoder);

    /// Packets are taken only up to one scan period past the newest encoder sample (see
    /// [`EncoderWatch`]), and the encoder and IMU are taken again before any further, so
    /// that a scan always finds the encoder samples that cover it, however the three
    /// topics' messages interleave on arrival: the scans are then the same as lockstep's.
    fn turn(
        &mut self,
        (packets, raw_imu, raw_encoder): Inboxes<'_, Self>,
        (scans, imu, encoder): Outboxes<'_, Self>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) {
        let scan_period_ns = self.ingest.config().scan_period_ns;
        loop {
            let taken = self.take_encoders(raw_encoder, encoder, clock, errors)
                + self.take_imus(raw_imu, imu, clock, errors);
            let limit_ns = self.encoder.packet_limit_ns(clock.now_ns(), scan_period_ns);
            let (packets_taken, held_back) =
                self.take_packets_until(packets, scans, limit_ns, clock, errors);
            if !held_back || taken + packets_taken == 0 {
                break;
            }
        }
    }

    /// Scans waiting for an encoder that has gone silent go out with held rotor angles.
    fn after_turn(&mut self, (scans, _, _): Outboxes<'_, Self>, clock: &dyn Clock) {
        if self.ingest.pending_scans() > 0 && self.encoder.silent(clock.now_ns()) {
            tracing::warn!(
                "ingest: no encoder sample for {ENCODER_SILENCE:?}; releasing scans with held rotor angles"
            );
            self.ingest.release_pending();
        }
        self.send_ready_scans(scans, clock);
    }

    fn finish(&mut self, (scans, _, _): Outboxes<'_, Self>, clock: &dyn Clock) {
        self.end_of_stream(scans, clock);
    }
}
