//! The ingest stage's core: one type that owns the IMU normaliser, the rotor track and the
//! scan assembler, and that the process shell (or the lockstep runner) feeds message by
//! message.

use aeos_isa::Isa;
use aeos_types::{Encoder, Imu, LidarPacket, LidarScan, RawEncoder, RawImu, Trace};

use crate::assembler::ScanAssembler;
use crate::imu::ImuNormaliser;
use crate::rotor::RotorTrack;
use crate::{IngestConfig, IngestError};

/// The pure core of the ingest stage. Every buffer is allocated in [`Ingest::new`]; no
/// method allocates afterwards.
///
/// Call [`take_scan`](Ingest::take_scan) until it returns false after every message. The
/// scans taken then depend only on the data, not on how the three topics interleave, as
/// long as each topic keeps its own order, the encoder covering a scan arrives before the
/// LiDAR runs more than `max_pending_scans` scans ahead, the encoder runs less than
/// `encoder_ring` samples ahead of the LiDAR, and packets of one sensor do not overlap in
/// time across a scan boundary.
#[derive(Debug)]
pub struct Ingest {
    config: IngestConfig,
    imu: ImuNormaliser,
    rotor: RotorTrack,
    assembler: ScanAssembler,
}

impl Ingest {
    /// Validates `config` and preallocates every buffer. Scans are written with the best
    /// instruction set of this CPU.
    pub fn new(config: IngestConfig) -> Result<Self, IngestError> {
        Self::with_isa(config, Isa::detect())
    }

    /// [`new`](Self::new), writing scans with `isa`; every instruction set gives the same
    /// bits.
    pub fn with_isa(config: IngestConfig, isa: Isa) -> Result<Self, IngestError> {
        config.validate()?;
        Ok(Self {
            imu: ImuNormaliser::new(),
            rotor: RotorTrack::new(config.encoder_ring),
            assembler: ScanAssembler::with_isa(&config, isa),
            config,
        })
    }

    pub fn config(&self) -> &IngestConfig {
        &self.config
    }

    /// Normalises units (standard gravity -> m/s^2, deg/s -> rad/s) and rejects non-finite
    /// values and times not after the previous sample. Writes every field of `out`; on
    /// error `out` is untouched.
    pub fn push_imu(&mut self, raw: &RawImu, out: &mut Imu) -> Result<(), IngestError> {
        self.imu.normalise(raw, out)
    }

    /// Converts ticks to an angle unwrapped against the previous sample by the shortest
    /// difference, with the finite-difference velocity (0 for the first sample), and keeps
    /// the sample for interpolating scan points. Rejects invalid ticks and times not after
    /// the previous sample. Writes every field of `out`; on error `out` is untouched.
    pub fn push_encoder(&mut self, raw: &RawEncoder, out: &mut Encoder) -> Result<(), IngestError> {
        let sample = self.rotor.push(raw)?;
        *out = Encoder {
            trace: Trace::derived(&raw.trace, raw.trace.seq),
            time_ns: sample.time_ns,
            angle: sample.angle,
            velocity: sample.velocity,
        };
        Ok(())
    }

    /// Sorts a packet's points into scans by sensor time, filtering non-finite, blind-zone
    /// and far returns into the counters of the scan each point falls in. A packet that is
    /// too long or earlier than the previous packet is rejected whole.
    pub fn push_packet(&mut self, packet: &LidarPacket) -> Result<(), IngestError> {
        self.assembler
            .push_packet(packet, self.rotor.newest_time_ns())
    }

    /// True when the oldest closed scan can be written: the encoder covers its end, or it
    /// has been released.
    pub fn scan_ready(&self) -> bool {
        self.assembler.scan_ready(self.rotor.newest_time_ns())
    }

    /// Writes the oldest ready scan into `out` and returns true; returns false with `out`
    /// untouched when none is ready. Writes every header field and `points[..len]` (in
    /// time order, each with its rotor angle), never `points[len..]`.
    pub fn take_scan(&mut self, out: &mut LidarScan) -> bool {
        self.assembler
            .take(&self.rotor, self.config.max_extrapolation_ns, out)
    }

    /// Marks every closed scan ready even without encoder coverage (for an encoder that has
    /// gone silent); their rotor angles past the newest sample are extrapolated or held.
    pub fn release_pending(&mut self) {
        self.assembler.release_pending();
    }

    /// End of stream: closes the scan being assembled (flagged `PARTIAL`) and releases
    /// every scan, so that `take_scan` drains all remaining points.
    pub fn finish(&mut self) {
        self.assembler.finish();
    }

    /// Closed scans not yet taken (ready or not).
    pub fn pending_scans(&self) -> usize {
        self.assembler.pending_scans()
    }
}

#[cfg(test)]
mod tests {
    use core::f64::consts::TAU;

    use aeos_types::{scan_flags, Encoder, LidarPacket, LidarScan, RawEncoder, SCAN_MAX_POINTS};
    use bytemuck::Zeroable;
    use proptest::prelude::*;

    use super::*;
    use crate::test_support::*;

    const ENCODER_PERIOD_NS: u64 = 2_500_000; // 400 Hz

    fn circular_difference(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(TAU);
        d.min(TAU - d)
    }

    #[test]
    fn encoder_output_has_every_field() {
        let mut ingest = ingest(IngestConfig::default());
        let mut raw = encoder(1_000, TICKS_PER_REV / 2);
        raw.trace.seq = 17;
        raw.trace.origin_time_ns = 1_000;
        let mut out = Encoder {
            trace: Trace {
                origin_time_ns: 9,
                seq: 9,
                stamps_ns: [9; aeos_types::STAGE_COUNT],
            },
            time_ns: 9,
            angle: 9.0,
            velocity: 9.0,
        };
        ingest.push_encoder(&raw, &mut out).expect("valid");
        assert_eq!(
            out,
            Encoder {
                trace: raw.trace,
                time_ns: 1_000,
                angle: core::f64::consts::PI,
                velocity: 0.0,
            }
        );
    }

    #[test]
    fn invalid_config_is_rejected_by_new() {
        let error = Ingest::new(IngestConfig {
            max_pending_scans: 0,
            ..IngestConfig::default()
        })
        .expect_err("invalid");
        assert!(error.to_string().contains("max_pending_scans"), "{error}");
    }

    /// Points every `spacing_ns` from `from_ns` to `to_ns`, in packets of `per_packet`.
    fn lidar_stream(
        from_ns: u64,
        to_ns: u64,
        spacing_ns: u32,
        per_packet: u32,
    ) -> Vec<Box<LidarPacket>> {
        let packet_ns = u64::from(spacing_ns * per_packet);
        (from_ns..to_ns)
            .step_by(packet_ns as usize)
            .map(|t| {
                let points: Vec<_> = (0..per_packet).map(|i| valid(i * spacing_ns)).collect();
                packet(t, &points)
            })
            .collect()
    }

    #[test]
    fn rotor_angles_at_8_rad_s_are_monotonic_and_true_within_1e_5() {
        let omega = 8.0;
        let mut ingest = ingest(IngestConfig::default());
        let mut scans = Vec::new();
        let mut encoder_time = 0;
        for packet in lidar_stream(MS, 500 * MS, 50_000, 20) {
            // The encoder runs 5 ms ahead of the LiDAR, as a real one about would.
            while encoder_time <= packet.time_ns + 5 * MS {
                let angle = omega * encoder_time as f64 / 1e9;
                push_encoder(&mut ingest, &encoder_at_angle(encoder_time, angle));
                encoder_time += ENCODER_PERIOD_NS;
            }
            ingest.push_packet(&packet).expect("valid");
            scans.extend(take_all(&mut ingest));
        }
        scans.extend(finish_all(&mut ingest));

        assert_eq!(scans.len(), 5);
        let mut checked = 0;
        for scan in &scans {
            assert_eq!(
                scan.flags & !scan_flags::PARTIAL,
                0,
                "seq {}",
                scan.trace.seq
            );
            let mut previous: Option<f32> = None;
            for p in scan.points() {
                let time_s = (scan.start_time_ns + u64::from(p.offset_ns)) as f64 / 1e9;
                let error = circular_difference(f64::from(p.rotor_angle), omega * time_s);
                assert!(
                    error < 1e-5,
                    "seq {} offset {}: error {error}",
                    scan.trace.seq,
                    p.offset_ns
                );
                assert!((0.0..core::f32::consts::TAU).contains(&p.rotor_angle));
                if let Some(previous) = previous {
                    let step = f64::from(p.rotor_angle - previous).rem_euclid(TAU);
                    assert!(
                        step < 1e-3,
                        "not monotonic: {previous} -> {}",
                        p.rotor_angle
                    );
                }
                previous = Some(p.rotor_angle);
                checked += 1;
            }
        }
        assert_eq!(checked, 499 * 20);
    }

    enum Event {
        Lidar(Box<LidarPacket>),
        Encoder(RawEncoder),
    }

    impl Event {
        fn time_ns(&self) -> u64 {
            match self {
                Event::Lidar(p) => p.time_ns,
                Event::Encoder(e) => e.time_ns,
            }
        }
    }

    /// Runs the events as the shell would: take every ready scan after each message.
    fn run(config: &IngestConfig, events: &[&Event]) -> Vec<Box<LidarScan>> {
        let mut ingest = ingest(config.clone());
        let mut scans = Vec::new();
        for event in events {
            match event {
                Event::Lidar(p) => ingest.push_packet(p).expect("valid packet"),
                Event::Encoder(e) => push_encoder(&mut ingest, e),
            }
            scans.extend(take_all(&mut ingest));
        }
        scans.extend(finish_all(&mut ingest));
        scans
    }

    fn as_bytes(scans: &[Box<LidarScan>]) -> Vec<&[u8]> {
        scans.iter().map(|s| bytemuck::bytes_of(&**s)).collect()
    }

    /// A small deterministic generator, so that the test data is varied but fixed.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> u32 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 33) as u32
        }
        fn unit(&mut self) -> f32 {
            self.next() as f32 / (1u64 << 31) as f32
        }
    }

    /// Five scans of packets with mixed returns (some filtered, some out of order inside
    /// a packet) and an encoder whose speed varies.
    fn synthetic_streams() -> (Vec<Event>, Vec<Event>) {
        let mut random = Lcg(7);
        let mut lidar = Vec::new();
        let mut time_ns = 3 * MS;
        while time_ns < 480 * MS {
            let packet_ns = u64::from(random.next() % 9 + 1) * MS;
            let points: Vec<_> = (0..random.next() % 200)
                .map(|_| {
                    let offset = random.next() % packet_ns as u32;
                    match random.next() % 10 {
                        0 => point(0.0, 0.0, 0.0, offset),
                        1 => point(f32::NAN, 1.0, 1.0, offset),
                        2 => point(150.0, 0.0, 0.0, offset),
                        _ => point(
                            random.unit() * 40.0 - 20.0,
                            random.unit() * 40.0 - 20.0,
                            random.unit() * 4.0,
                            offset,
                        ),
                    }
                })
                .collect();
            lidar.push(Event::Lidar(packet(time_ns, &points)));
            time_ns += packet_ns;
        }
        let encoder = (0..=500 * MS / ENCODER_PERIOD_NS)
            .map(|i| {
                let t = i * ENCODER_PERIOD_NS;
                let s = t as f64 / 1e9;
                Event::Encoder(encoder_at_angle(t, 3.0 * s + 2.0 * (5.0 * s).sin()))
            })
            .collect();
        (lidar, encoder)
    }

    /// Merges two streams, each in its own order, with `lead_ns` added to the first
    /// stream's times when deciding which goes next.
    fn merged<'a>(first: &'a [Event], second: &'a [Event], lead_ns: i64) -> Vec<&'a Event> {
        let (mut i, mut j) = (0, 0);
        let mut out = Vec::new();
        while i < first.len() || j < second.len() {
            let take_first = j == second.len()
                || (i < first.len()
                    && first[i].time_ns() as i64 - lead_ns <= second[j].time_ns() as i64);
            if take_first {
                out.push(&first[i]);
                i += 1;
            } else {
                out.push(&second[j]);
                j += 1;
            }
        }
        out
    }

    #[test]
    fn scans_do_not_depend_on_how_the_topics_interleave() {
        let (lidar, encoder) = synthetic_streams();
        let config = IngestConfig::default();
        let scan_ns = config.scan_period_ns as i64;

        let encoder_first: Vec<_> = encoder.iter().chain(&lidar).collect();
        let reference = run(&config, &encoder_first);
        assert_eq!(reference.len(), 5);
        assert!(reference
            .iter()
            .all(|s| s.flags & scan_flags::ROTOR_EXTRAPOLATED == 0));
        assert!(reference.iter().map(|s| s.len).sum::<u32>() > 1000);
        let expected = as_bytes(&reference);

        // The LiDAR runs a whole stream ahead: needs room for all scans to wait.
        let lidar_first: Vec<_> = lidar.iter().chain(&encoder).collect();
        let roomy = IngestConfig {
            max_pending_scans: 8,
            ..config.clone()
        };
        assert_eq!(
            as_bytes(&run(&roomy, &lidar_first)),
            expected,
            "lidar first"
        );
        for lead_ns in [
            -2 * scan_ns,
            -1,
            0,
            1,
            7 * MS as i64,
            2 * scan_ns,
            3 * scan_ns + 5,
        ] {
            let interleaved = merged(&lidar, &encoder, lead_ns);
            assert_eq!(
                as_bytes(&run(&config, &interleaved)),
                expected,
                "lidar leading by {lead_ns} ns"
            );
        }
    }

    #[derive(Debug, Clone)]
    enum Return {
        Valid(f32, f32, f32),
        Origin,
        NotFinite,
        Far,
    }

    fn arbitrary_return() -> impl Strategy<Value = Return> {
        prop_oneof![
            6 => (-30.0f32..30.0, -30.0f32..30.0, -5.0f32..5.0)
                .prop_map(|(x, y, z)| Return::Valid(x, y, z)),
            1 => Just(Return::Origin),
            1 => Just(Return::NotFinite),
            1 => Just(Return::Far),
        ]
    }

    /// Packets as (gap before it in ms, returns with offsets as fractions of the gap to the
    /// next packet), so that packets never overlap.
    fn arbitrary_packets() -> impl Strategy<Value = Vec<(u64, Vec<(f64, Return)>)>> {
        prop::collection::vec(
            (
                1u64..60,
                prop::collection::vec((0.0f64..1.0, arbitrary_return()), 0..25),
            ),
            1..25,
        )
    }

    fn build_streams(
        packets: &[(u64, Vec<(f64, Return)>)],
        omega: f64,
    ) -> (Vec<Event>, Vec<Event>, u32) {
        let mut lidar = Vec::new();
        let mut total_points = 0;
        let mut time_ns = 0;
        for (i, (gap_ms, returns)) in packets.iter().enumerate() {
            time_ns += gap_ms * MS;
            let next_gap_ns = packets.get(i + 1).map_or(10 * MS, |next| next.0 * MS);
            let points: Vec<_> = returns
                .iter()
                .map(|(fraction, r)| {
                    let offset = (next_gap_ns as f64 * fraction) as u32;
                    match *r {
                        Return::Valid(x, y, z) => point(x, y, z + 0.5, offset),
                        Return::Origin => point(0.0, 0.0, 0.0, offset),
                        Return::NotFinite => point(1.0, f32::NEG_INFINITY, 1.0, offset),
                        Return::Far => point(0.0, 0.0, -200.0, offset),
                    }
                })
                .collect();
            total_points += points.len() as u32;
            lidar.push(Event::Lidar(packet(time_ns, &points)));
        }
        let encoder = (0..=(time_ns + 20 * MS) / ENCODER_PERIOD_NS)
            .map(|i| {
                let t = i * ENCODER_PERIOD_NS;
                Event::Encoder(encoder_at_angle(t, omega * t as f64 / 1e9))
            })
            .collect();
        (lidar, encoder, total_points)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn every_point_is_accounted_for_and_interleaving_does_not_matter(
            packets in arbitrary_packets(),
            omega in -30.0f64..30.0,
            picks in prop::collection::vec(any::<bool>(), 0..600),
        ) {
            let (lidar, encoder, total_points) = build_streams(&packets, omega);
            let config = IngestConfig { max_pending_scans: 64, ..IngestConfig::default() };

            let encoder_first: Vec<_> = encoder.iter().chain(&lidar).collect();
            let reference = run(&config, &encoder_first);
            let accounted: u32 = reference
                .iter()
                .map(|s| {
                    s.len + s.dropped_nonfinite + s.dropped_blind + s.dropped_far
                        + s.dropped_overflow + s.dropped_late
                })
                .sum();
            prop_assert_eq!(accounted, total_points);
            for pair in reference.windows(2) {
                prop_assert!(pair[0].trace.seq < pair[1].trace.seq);
            }
            for scan in &reference {
                prop_assert_eq!(scan.start_time_ns, scan.trace.seq * config.scan_period_ns);
                prop_assert!(scan.points().windows(2).all(|w| w[0].offset_ns <= w[1].offset_ns));
                prop_assert!((scan.len as usize) <= SCAN_MAX_POINTS);
                prop_assert_eq!(scan.dropped_late, 0);
            }

            // An arbitrary interleaving that keeps each topic's own order.
            let (mut l, mut e) = (lidar.iter(), encoder.iter());
            let mut shuffled: Vec<&Event> = Vec::new();
            for pick in picks {
                if let Some(event) = if pick { l.next() } else { e.next() } {
                    shuffled.push(event);
                }
            }
            shuffled.extend(l);
            shuffled.extend(e);
            let interleaved = run(&config, &shuffled);
            prop_assert_eq!(as_bytes(&interleaved), as_bytes(&reference));
        }
    }

    #[test]
    fn take_scan_does_not_touch_an_output_when_nothing_is_ready() {
        let mut ingest = ingest(IngestConfig::default());
        let mut scan = bytemuck::zeroed_box::<LidarScan>();
        scan.len = 99;
        assert!(!ingest.take_scan(&mut scan));
        assert_eq!(scan.len, 99);
        assert_eq!(scan.trace, Trace::zeroed());
    }
}
