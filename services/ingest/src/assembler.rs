//! Scan assembly: LiDAR packets (`sensor/lidar`) -> one [`LidarScan`] per scan period.
//!
//! Scan `k` collects the points whose sensor time lies in `[k * P, (k + 1) * P)`. It is
//! *closed* once a point or packet at or after its end has arrived, and *ready* once it is
//! closed and either the encoder covers its end or it has been released. Points keep
//! joining any scan that has not been taken yet, so how the caller interleaves LiDAR and
//! encoder messages does not change a scan as long as packets of one sensor do not overlap
//! in time across a scan boundary.

use aeos_types::{
    scan_flags, LidarPacket, LidarScan, Message, RawLidarPoint, Stage, Trace, PACKET_MAX_POINTS,
    SCAN_MAX_POINTS, STAGE_COUNT,
};

use aeos_isa::{Isa, Level};

use crate::points_out::PointsOut;
use crate::rotor::RotorTrack;
use crate::{IngestConfig, IngestError};

/// A point accepted into a pending scan. `arrival` makes sorting by
/// `(offset_ns, arrival)` equal to a stable sort by time without a sort buffer.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StagedPoint {
    pub x: f32,
    pub y: f32,
    pub z: f32,
    pub intensity: f32,
    pub offset_ns: u32,
    arrival: u32,
}

impl StagedPoint {
    fn order_key(&self) -> u64 {
        (u64::from(self.offset_ns) << 32) | u64::from(self.arrival)
    }
}

/// The range filter, as squared ranges so that no square root is taken per point.
#[derive(Debug, Clone, Copy)]
struct RangeFilter {
    blind_zone_sq: f64,
    max_range_sq: f64,
}

/// A scan being assembled or waiting to be taken; one per pool slot.
struct PendingScan {
    index: u64,
    /// Trace of the first packet that contributed a point (filtered or not).
    first_packet_trace: Trace,
    /// Source stamp of the newest packet with points in this scan: the scan is complete
    /// once that packet is in, so latency counts from its publication.
    last_source_stamp_ns: u64,
    sensor_id: u32,
    flags: u32,
    dropped_nonfinite: u32,
    dropped_blind: u32,
    dropped_far: u32,
    dropped_overflow: u32,
    /// Closed by [`ScanAssembler::finish`] before its period ended.
    closed_early: bool,
    /// Ready regardless of encoder coverage.
    released: bool,
    points: Vec<StagedPoint>,
}

impl core::fmt::Debug for PendingScan {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("PendingScan")
            .field("index", &self.index)
            .field("points", &self.points.len())
            .field("flags", &self.flags)
            .field("closed_early", &self.closed_early)
            .field("released", &self.released)
            .finish_non_exhaustive()
    }
}

impl PendingScan {
    fn new() -> Self {
        Self {
            index: 0,
            first_packet_trace: Trace {
                origin_time_ns: 0,
                seq: 0,
                stamps_ns: [0; STAGE_COUNT],
            },
            last_source_stamp_ns: 0,
            sensor_id: 0,
            flags: 0,
            dropped_nonfinite: 0,
            dropped_blind: 0,
            dropped_far: 0,
            dropped_overflow: 0,
            closed_early: false,
            released: false,
            points: Vec::with_capacity(SCAN_MAX_POINTS),
        }
    }

    fn start(&mut self, index: u64, packet: &LidarPacket) {
        self.index = index;
        self.first_packet_trace = packet.trace;
        self.last_source_stamp_ns = packet.trace.stamps_ns[Stage::Source as usize];
        self.sensor_id = packet.sensor_id;
        self.flags = 0;
        self.dropped_nonfinite = 0;
        self.dropped_blind = 0;
        self.dropped_far = 0;
        self.dropped_overflow = 0;
        self.closed_early = false;
        self.released = false;
        self.points.clear();
    }

    fn add(&mut self, raw: &RawLidarPoint, offset_ns: u32, filter: RangeFilter) {
        if !(raw.x.is_finite() && raw.y.is_finite() && raw.z.is_finite()) {
            self.dropped_nonfinite = self.dropped_nonfinite.saturating_add(1);
            return;
        }
        let (x, y, z) = (f64::from(raw.x), f64::from(raw.y), f64::from(raw.z));
        let range_sq = x * x + y * y + z * z;
        if range_sq < filter.blind_zone_sq {
            self.dropped_blind = self.dropped_blind.saturating_add(1);
        } else if range_sq > filter.max_range_sq {
            self.dropped_far = self.dropped_far.saturating_add(1);
        } else if self.points.len() >= SCAN_MAX_POINTS {
            self.dropped_overflow = self.dropped_overflow.saturating_add(1);
            self.flags |= scan_flags::OVERFLOW;
        } else {
            self.points.push(StagedPoint {
                x: raw.x,
                y: raw.y,
                z: raw.z,
                intensity: raw.intensity,
                offset_ns,
                // < SCAN_MAX_POINTS
                arrival: self.points.len() as u32,
            });
        }
    }
}

/// Assembles scans from packets in a fixed pool of scan buffers.
///
/// The pool has `max_pending_scans + 2` buffers: up to `max_pending_scans` closed scans
/// waiting for the encoder, the scan being assembled, and one scan released inside
/// `push_packet` that waits for the caller's `take`.
#[derive(Debug)]
pub struct ScanAssembler {
    scan_period_ns: u64,
    completion_gap_ns: u64,
    filter: RangeFilter,
    max_waiting: usize,
    slots: Vec<PendingScan>,
    /// Slots of the scans not yet taken, by ascending scan index.
    order: Vec<usize>,
    free: Vec<usize>,
    packet_clock: aeos_types::StampGate,
    /// Latest point or packet time seen: scans ending at or before it are closed.
    watermark_ns: u64,
    /// Lowest scan index that may still be emitted (one past the last taken).
    next_index: u64,
    /// Points for already taken scans, reported in the next emitted scan's `dropped_late`.
    late_points: u32,
    /// Points that found no free buffer, reported in the next emitted scan's
    /// `dropped_overflow`.
    unstored_points: u32,
    /// The instruction set the scan's points are written with.
    isa: Isa,
}

impl ScanAssembler {
    /// Preallocates every buffer. `config` must be valid ([`IngestConfig::validate`]).
    /// Points are written with the best instruction set of this CPU.
    pub fn new(config: &IngestConfig) -> Self {
        Self::with_isa(config, Isa::detect())
    }

    /// [`new`](Self::new), writing points with `isa`; every instruction set gives the
    /// same bits.
    pub fn with_isa(config: &IngestConfig, isa: Isa) -> Self {
        let pool = config.max_pending_scans + 2;
        let blind = f64::from(config.blind_zone_m);
        let max_range = f64::from(config.max_range_m);
        Self {
            scan_period_ns: config.scan_period_ns.max(1),
            completion_gap_ns: config.completion_gap_ns.min(config.scan_period_ns / 2),
            filter: RangeFilter {
                blind_zone_sq: blind * blind,
                max_range_sq: max_range * max_range,
            },
            max_waiting: config.max_pending_scans,
            slots: (0..pool).map(|_| PendingScan::new()).collect(),
            order: Vec::with_capacity(pool),
            free: (0..pool).rev().collect(),
            packet_clock: aeos_types::StampGate::new(false),
            watermark_ns: 0,
            next_index: 0,
            late_points: 0,
            unstored_points: 0,
            isa,
        }
    }

    fn end_time_ns(&self, index: u64) -> u64 {
        index.saturating_add(1).saturating_mul(self.scan_period_ns)
    }

    fn is_closed(&self, slot: usize) -> bool {
        let scan = &self.slots[slot];
        scan.closed_early
            || self.end_time_ns(scan.index)
                <= self.watermark_ns.saturating_add(self.completion_gap_ns)
    }

    fn is_ready(&self, slot: usize, encoder_newest_ns: Option<u64>) -> bool {
        let scan = &self.slots[slot];
        self.is_closed(slot)
            && (scan.released
                || encoder_newest_ns.is_some_and(|t| t >= self.end_time_ns(scan.index)))
    }

    fn is_waiting(&self, slot: usize, encoder_newest_ns: Option<u64>) -> bool {
        self.is_closed(slot) && !self.is_ready(slot, encoder_newest_ns)
    }

    /// Sorts the points of one packet into their scans. `encoder_newest_ns` is the time of
    /// the newest encoder sample, for deciding which closed scans are still waiting.
    pub fn push_packet(
        &mut self,
        packet: &LidarPacket,
        encoder_newest_ns: Option<u64>,
    ) -> Result<(), IngestError> {
        if packet.len as usize > PACKET_MAX_POINTS {
            return Err(IngestError::PacketTooLong {
                len: packet.len,
                capacity: PACKET_MAX_POINTS,
            });
        }
        crate::error::gate(&mut self.packet_clock, LidarPacket::TOPIC, packet.time_ns)?;

        let mut latest_ns = packet.time_ns;
        let mut unstored = 0u32;
        for raw in packet.points() {
            let time_ns = packet.time_ns.saturating_add(u64::from(raw.offset_ns));
            latest_ns = latest_ns.max(time_ns);
            let index = time_ns / self.scan_period_ns;
            if index < self.next_index {
                self.late_points = self.late_points.saturating_add(1);
                continue;
            }
            let Some(slot) = self.slot_for(index, packet) else {
                unstored += 1;
                continue;
            };
            // Less than scan_period_ns, which fits in u32 (validated).
            let offset_ns = (time_ns - index * self.scan_period_ns) as u32;
            self.slots[slot].add(raw, offset_ns, self.filter);
            self.slots[slot].last_source_stamp_ns = packet.trace.stamps_ns[Stage::Source as usize];
        }
        self.watermark_ns = self.watermark_ns.max(latest_ns);

        if unstored > 0 {
            self.unstored_points = self.unstored_points.saturating_add(unstored);
            tracing::warn!(
                topic = LidarPacket::TOPIC,
                packet_time_ns = packet.time_ns,
                dropped = unstored,
                buffers = self.slots.len(),
                "every scan buffer holds a scan that has not been taken; points dropped \
                 (call take_scan until it returns false after every message)"
            );
        }
        self.release_excess(encoder_newest_ns);
        Ok(())
    }

    /// The slot of scan `index`, starting the scan in a free slot if it has none yet.
    fn slot_for(&mut self, index: u64, packet: &LidarPacket) -> Option<usize> {
        // Most points belong to the newest scan: search from the back.
        let mut insert_at = 0;
        for (position, &slot) in self.order.iter().enumerate().rev() {
            let existing = self.slots[slot].index;
            if existing == index {
                return Some(slot);
            }
            if existing < index {
                insert_at = position + 1;
                break;
            }
        }
        let slot = self.free.pop()?;
        self.slots[slot].start(index, packet);
        self.order.insert(insert_at, slot);
        Some(slot)
    }

    /// Releases the oldest waiting scans while more than `max_pending_scans` wait.
    fn release_excess(&mut self, encoder_newest_ns: Option<u64>) {
        let waiting = self
            .order
            .iter()
            .filter(|&&slot| self.is_waiting(slot, encoder_newest_ns))
            .count();
        let mut excess = waiting.saturating_sub(self.max_waiting);
        for position in 0..self.order.len() {
            if excess == 0 {
                break;
            }
            let slot = self.order[position];
            if self.is_waiting(slot, encoder_newest_ns) {
                self.slots[slot].released = true;
                excess -= 1;
                tracing::warn!(
                    scan = self.slots[slot].index,
                    waiting,
                    max_pending_scans = self.max_waiting,
                    encoder_newest_ns,
                    "encoder does not cover the closed scans; releasing the oldest with \
                     extrapolated rotor angles"
                );
            }
        }
    }

    /// Marks every closed scan ready, with or without encoder coverage.
    pub fn release_pending(&mut self) {
        for &slot in &self.order {
            if self.is_closed(slot) {
                self.slots[slot].released = true;
            }
        }
    }

    /// Closes every scan (the unfinished ones flagged `PARTIAL`) and releases them all.
    pub fn finish(&mut self) {
        for position in 0..self.order.len() {
            let slot = self.order[position];
            if !self.is_closed(slot) {
                let scan = &mut self.slots[slot];
                scan.closed_early = true;
                scan.flags |= scan_flags::PARTIAL;
            }
            self.slots[slot].released = true;
        }
    }

    /// Closed scans not yet taken.
    pub fn pending_scans(&self) -> usize {
        self.order
            .iter()
            .filter(|&&slot| self.is_closed(slot))
            .count()
    }

    /// True when the oldest scan not yet taken is ready.
    pub fn scan_ready(&self, encoder_newest_ns: Option<u64>) -> bool {
        self.order
            .first()
            .is_some_and(|&slot| self.is_ready(slot, encoder_newest_ns))
    }

    /// Writes the oldest ready scan into `out` (header and `points[..len]`) with rotor
    /// angles from `rotor`, and returns true; false and `out` untouched when none is ready.
    pub fn take(
        &mut self,
        rotor: &RotorTrack,
        max_extrapolation_ns: u64,
        out: &mut LidarScan,
    ) -> bool {
        if !self.scan_ready(rotor.newest_time_ns()) {
            return false;
        }
        let slot = self.order.remove(0);
        let start_time_ns = self.slots[slot].index * self.scan_period_ns;
        let end_time_ns = self.end_time_ns(self.slots[slot].index);
        let scan = &mut self.slots[slot];

        if !scan.points.is_sorted_by_key(|p| p.offset_ns) {
            scan.points.sort_unstable_by_key(StagedPoint::order_key);
        }
        let mut flags = scan.flags;
        if rotor.is_empty() {
            flags |= scan_flags::NO_ENCODER;
        }
        let mut interpolator = rotor.interpolator(max_extrapolation_ns);
        let points = PointsOut {
            staged: &scan.points,
            start_time_ns,
            out: &mut out.points[..],
        };
        flags |= match self.isa.level() {
            Level::Baseline => points.write(&mut interpolator),
            #[cfg(target_arch = "x86_64")]
            // SAFETY: an `Isa` of level `Avx2Fma` or above exists only where run-time
            // detection found AVX2 and FMA on this CPU.
            Level::Avx2Fma | Level::Avx512 | Level::Avx512Vnni => unsafe {
                points.write_avx2(&mut interpolator)
            },
        };
        if self.unstored_points > 0 {
            flags |= scan_flags::OVERFLOW;
        }

        let mut trace = Trace::derived(&scan.first_packet_trace, scan.index);
        trace.origin_time_ns = start_time_ns;
        trace.stamps_ns[Stage::Source as usize] = scan.last_source_stamp_ns;
        out.trace = trace;
        out.start_time_ns = start_time_ns;
        out.end_time_ns = end_time_ns;
        out.sensor_id = scan.sensor_id;
        // At most SCAN_MAX_POINTS.
        out.len = scan.points.len() as u32;
        out.flags = flags;
        out.dropped_nonfinite = scan.dropped_nonfinite;
        out.dropped_blind = scan.dropped_blind;
        out.dropped_far = scan.dropped_far;
        out.dropped_overflow = scan.dropped_overflow.saturating_add(self.unstored_points);
        out.dropped_late = self.late_points;

        self.next_index = scan.index + 1;
        scan.points.clear();
        self.free.push(slot);
        self.late_points = 0;
        self.unstored_points = 0;
        true
    }
}

#[cfg(test)]
mod tests {
    use aeos_types::{scan_flags, ScanPoint, Stage, SCAN_MAX_POINTS};

    use crate::test_support::*;
    use crate::{IngestConfig, IngestError};

    fn offsets_ms(scan: &aeos_types::LidarScan) -> Vec<f64> {
        scan.points()
            .iter()
            .map(|p| p.offset_ns as f64 / MS as f64)
            .collect()
    }

    /// Scans written on every instruction set of this CPU are the baseline's, byte for
    /// byte, with the rotor turning through several wraps either way (backwards, the
    /// unwrapped angles are negative), points on encoder samples, and angles extrapolated
    /// past the encoder at the end.
    #[test]
    fn every_instruction_set_writes_the_same_scans() {
        use aeos_isa::Isa;
        for rate in [8.0, -8.0] {
            let baseline = scans_written(Isa::baseline(), rate);
            assert!(baseline.len() >= 3, "{} scans", baseline.len());
            for isa in Isa::all_available() {
                assert!(
                    scans_written(isa, rate) == baseline,
                    "{isa:?} at {rate} rad/s"
                );
            }
        }
    }

    fn scans_written(isa: aeos_isa::Isa, rate: f64) -> Vec<Vec<u8>> {
        {
            let mut ingest = crate::Ingest::with_isa(IngestConfig::default(), isa).expect("valid");
            for k in 0..=40 {
                let time_ns = k * 7 * MS;
                push_encoder(
                    &mut ingest,
                    &encoder_at_angle(time_ns, rate * time_ns as f64 * 1e-9),
                );
            }
            for p in 0..30 {
                let points: Vec<_> = (0..100)
                    .map(|i| point(1.0 + i as f32, -2.0, 0.5, (i * 97_003) as u32))
                    .collect();
                ingest
                    .push_packet(&packet(p * 10 * MS, &points))
                    .expect("valid");
            }
            let mut scans = take_all(&mut ingest);
            scans.extend(finish_all(&mut ingest));
            scans
                .iter()
                .map(|scan| bytemuck::bytes_of(&**scan).to_vec())
                .collect()
        }
    }

    #[test]
    fn a_packet_straddling_a_boundary_is_split_by_point_time() {
        let mut ingest = ingest(IngestConfig::default());
        let points: Vec<_> = (0..=10).map(|i| valid(i * MS as u32)).collect();
        ingest
            .push_packet(&packet(95 * MS, &points))
            .expect("valid");
        assert_eq!(
            ingest.pending_scans(),
            1,
            "scan 0 closed by its successor's points"
        );
        assert!(!ingest.scan_ready(), "waits for the encoder");
        assert!(take_all(&mut ingest).is_empty());

        push_encoder(&mut ingest, &encoder(0, 0));
        push_encoder(&mut ingest, &encoder(99 * MS, 0));
        assert!(
            !ingest.scan_ready(),
            "the encoder must reach the scan's end"
        );
        push_encoder(&mut ingest, &encoder(100 * MS, 0));
        assert!(ingest.scan_ready());

        let first = take_all(&mut ingest);
        assert_eq!(first.len(), 1, "scan 1 is still open");
        let scan = &first[0];
        assert_eq!(
            (scan.start_time_ns, scan.end_time_ns, scan.len),
            (0, 100 * MS, 5)
        );
        assert_eq!(offsets_ms(scan), [95.0, 96.0, 97.0, 98.0, 99.0]);
        assert_eq!((scan.trace.seq, scan.trace.origin_time_ns), (0, 0));
        assert_eq!(scan.flags, 0);

        let rest = finish_all(&mut ingest);
        assert_eq!(rest.len(), 1);
        let scan = &rest[0];
        assert_eq!(
            (scan.start_time_ns, scan.end_time_ns, scan.len),
            (100 * MS, 200 * MS, 6)
        );
        assert_eq!(offsets_ms(scan), [0.0, 1.0, 2.0, 3.0, 4.0, 5.0]);
        assert_eq!(scan.trace.seq, 1);
        assert_eq!(scan.flags & scan_flags::PARTIAL, scan_flags::PARTIAL);
        assert_eq!(ingest.pending_scans(), 0);
    }

    #[test]
    fn filtered_points_are_counted_in_their_own_scan() {
        let mut ingest = ingest(IngestConfig::default());
        let scan_1 = [
            point(0.0, 0.0, 0.0, 0),           // no return
            point(0.05, 0.0, 0.0, 1),          // blind zone
            point(0.1, 0.0, 0.0, 2),           // exactly at the blind zone: kept
            point(f32::NAN, 0.0, 0.0, 3),      // non-finite
            point(0.0, 0.0, f32::INFINITY, 4), // non-finite
            point(100.5, 0.0, 0.0, 5),         // far
            point(0.0, 60.0, 80.0, 6),         // exactly at max range: kept
            point(0.0, -5.0, 0.0, 7),
        ];
        ingest
            .push_packet(&packet(100 * MS, &scan_1))
            .expect("valid");
        // Scan 2 gets only a filtered point; scan 3 gets nothing.
        ingest
            .push_packet(&packet(250 * MS, &[point(f32::NAN, 1.0, 1.0, 0)]))
            .expect("valid");
        ingest
            .push_packet(&packet(450 * MS, &[valid(0)]))
            .expect("valid");
        let scans = finish_all(&mut ingest);
        let summary: Vec<_> = scans
            .iter()
            .map(|s| {
                (
                    s.trace.seq,
                    s.len,
                    s.dropped_nonfinite,
                    s.dropped_blind,
                    s.dropped_far,
                )
            })
            .collect();
        assert_eq!(summary, [(1, 3, 2, 2, 1), (2, 0, 1, 0, 0), (4, 1, 0, 0, 0)]);
        let kept: Vec<_> = scans[0].points().iter().map(|p| (p.x, p.y, p.z)).collect();
        assert_eq!(kept, [(0.1, 0.0, 0.0), (0.0, 60.0, 80.0), (0.0, -5.0, 0.0)]);
    }

    #[test]
    fn points_beyond_the_capacity_overflow() {
        let mut ingest = ingest(IngestConfig::default());
        let full_packet: Vec<_> = (0..aeos_types::PACKET_MAX_POINTS as u32)
            .map(valid)
            .collect();
        let packets = 12;
        for i in 0..packets {
            ingest
                .push_packet(&packet(i * MS, &full_packet))
                .expect("valid");
        }
        let scans = finish_all(&mut ingest);
        assert_eq!(scans.len(), 1);
        let scan = &scans[0];
        assert_eq!(scan.len as usize, SCAN_MAX_POINTS);
        let pushed = packets as usize * full_packet.len();
        assert_eq!(scan.dropped_overflow as usize, pushed - SCAN_MAX_POINTS);
        assert_ne!(scan.flags & scan_flags::OVERFLOW, 0);
    }

    #[test]
    fn points_for_a_taken_scan_are_late_and_a_pending_scan_still_accepts_them() {
        // Overlapping packets: the second brings a point for scan 0 after scan 0 closed.
        let first = packet(95 * MS, &[valid(0), valid(6 * MS as u32)]);
        let second = packet(96 * MS, &[valid(MS as u32), valid(6 * MS as u32)]);

        let mut taken_early = ingest(IngestConfig::default());
        push_encoder(&mut taken_early, &encoder(0, 0));
        push_encoder(&mut taken_early, &encoder(300 * MS, 0));
        taken_early.push_packet(&first).expect("valid");
        let scan_0 = take_all(&mut taken_early);
        assert_eq!(scan_0.len(), 1);
        assert_eq!(scan_0[0].len, 1);
        taken_early.push_packet(&second).expect("valid");
        let scan_1 = finish_all(&mut taken_early);
        assert_eq!(scan_1.len(), 1);
        assert_eq!((scan_1[0].trace.seq, scan_1[0].len), (1, 2));
        assert_eq!(scan_1[0].dropped_late, 1);

        let mut still_pending = ingest(IngestConfig::default());
        still_pending.push_packet(&first).expect("valid");
        still_pending.push_packet(&second).expect("valid");
        let scans = finish_all(&mut still_pending);
        let lens: Vec<_> = scans.iter().map(|s| (s.len, s.dropped_late)).collect();
        assert_eq!(lens, [(2, 0), (2, 0)]);
        assert_eq!(offsets_ms(&scans[0]), [95.0, 97.0]);
    }

    #[test]
    fn points_of_interleaved_packets_come_out_in_stable_time_order() {
        let mut ingest = ingest(IngestConfig::default());
        let mut first = packet(0, &[valid(0), valid(20 * MS as u32), valid(40 * MS as u32)]);
        let mut second = packet(10 * MS, &[valid(0), valid(10 * MS as u32)]);
        for (i, p) in first.points[..3].iter_mut().enumerate() {
            p.intensity = i as f32 + 1.0;
        }
        for (i, p) in second.points[..2].iter_mut().enumerate() {
            p.intensity = i as f32 + 4.0;
        }
        ingest.push_packet(&first).expect("valid");
        ingest.push_packet(&second).expect("valid");
        let scans = finish_all(&mut ingest);
        let order: Vec<_> = scans[0]
            .points()
            .iter()
            .map(|p| (p.offset_ns / MS as u32, p.intensity))
            .collect();
        assert_eq!(
            order,
            [(0, 1.0), (10, 4.0), (20, 2.0), (20, 5.0), (40, 3.0)]
        );

        // Large enough that an unstable sort would reorder equal times.
        let mut ingest = crate::test_support::ingest(IngestConfig::default());
        let mut shuffled: Vec<_> = (0..2000u32)
            .map(|i| valid((i * 7919 % 13) * 1000))
            .collect();
        for (arrival, p) in shuffled.iter_mut().enumerate() {
            p.intensity = arrival as f32;
        }
        ingest.push_packet(&packet(0, &shuffled)).expect("valid");
        let scans = finish_all(&mut ingest);
        let sorted = scans[0].points();
        assert_eq!(sorted.len(), 2000);
        for pair in sorted.windows(2) {
            let in_order = pair[0].offset_ns < pair[1].offset_ns
                || (pair[0].offset_ns == pair[1].offset_ns
                    && pair[0].intensity < pair[1].intensity);
            assert!(in_order, "{pair:?}");
        }
    }

    #[test]
    fn rejected_packets_are_ignored_whole() {
        let mut ingest = ingest(IngestConfig::default());
        ingest
            .push_packet(&packet(200 * MS, &[valid(0)]))
            .expect("valid");
        let error = ingest
            .push_packet(&packet(150 * MS, &[valid(0), valid(1)]))
            .expect_err("backwards");
        assert!(matches!(
            error,
            IngestError::OutOfOrder {
                topic: "sensor/lidar",
                previous_ns: 200_000_000,
                got_ns: 150_000_000
            }
        ));
        let message = error.to_string();
        assert!(
            message.contains("200000000") && message.contains("150000000"),
            "{message}"
        );
        ingest
            .push_packet(&packet(200 * MS, &[valid(1)]))
            .expect("equal packet times are fine");

        let mut too_long = packet(210 * MS, &[valid(0)]);
        too_long.len = aeos_types::PACKET_MAX_POINTS as u32 + 1;
        let error = ingest.push_packet(&too_long).expect_err("too long");
        assert!(error.to_string().contains("2049"), "{error}");

        let scans = finish_all(&mut ingest);
        assert_eq!(scans.len(), 1);
        assert_eq!(scans[0].len, 2);
    }

    #[test]
    fn three_garbage_stamps_are_refused_alone_and_the_next_95_packets_go_through() {
        let mut ingest = ingest(IngestConfig::default());
        ingest
            .push_packet(&packet(100 * MS, &[valid(0)]))
            .expect("valid");
        for _ in 0..3 {
            let error = ingest
                .push_packet(&packet(u64::MAX, &[valid(0)]))
                .expect_err("far from the clock");
            assert!(
                matches!(error, IngestError::FarFromClock { previous_ns, .. } if previous_ns == 100 * MS),
                "{error}"
            );
        }
        for k in 1..=95u64 {
            ingest
                .push_packet(&packet(100 * MS + k * MS, &[valid(0)]))
                .unwrap_or_else(|e| panic!("packet {k} after the garbage: {e}"));
        }
    }

    #[test]
    fn the_header_carries_the_last_packets_source_stamp_and_the_tail_is_untouched() {
        let mut ingest = ingest(IngestConfig::default());
        let mut first = packet(305 * MS, &[valid(0), valid(1)]);
        first.trace.seq = 9;
        first.trace.stamp(Stage::Source, 123);
        let mut second = packet(306 * MS, &[valid(0)]);
        second.trace.stamp(Stage::Source, 456);
        ingest.push_packet(&first).expect("valid");
        ingest.push_packet(&second).expect("valid");
        ingest.finish();

        let mut scan = bytemuck::zeroed_box::<aeos_types::LidarScan>();
        let sentinel = ScanPoint {
            x: 7.0,
            y: 7.0,
            z: 7.0,
            intensity: 7.0,
            offset_ns: 7,
            rotor_angle: 7.0,
        };
        scan.points[3] = sentinel;
        scan.points[SCAN_MAX_POINTS - 1] = sentinel;
        assert!(ingest.take_scan(&mut scan));
        assert_eq!(scan.len, 3);
        assert_eq!(scan.points[3], sentinel);
        assert_eq!(scan.points[SCAN_MAX_POINTS - 1], sentinel);
        assert_eq!(scan.trace.origin_time_ns, 300 * MS);
        assert_eq!(scan.trace.seq, 3);
        assert_eq!(scan.trace.stamp_of(Stage::Source), Some(456));
        assert_eq!(scan.trace.stamp_of(Stage::Ingest), None);
        assert_eq!(scan.sensor_id, 3);

        let before = scan.trace;
        assert!(!ingest.take_scan(&mut scan), "nothing left");
        assert_eq!(scan.trace, before, "untouched when nothing is ready");
    }

    #[test]
    fn scan_numbers_are_absolute_so_a_restart_shows_a_gap() {
        let mut before_restart = ingest(IngestConfig::default());
        for t in (0..350).step_by(50) {
            before_restart
                .push_packet(&packet(t * MS, &[valid(0)]))
                .expect("valid");
        }
        let seqs: Vec<_> = finish_all(&mut before_restart)
            .iter()
            .map(|s| s.trace.seq)
            .collect();
        assert_eq!(seqs, [0, 1, 2, 3]);

        let mut after_restart = ingest(IngestConfig::default());
        for t in (720..950).step_by(50) {
            after_restart
                .push_packet(&packet(t * MS, &[valid(0)]))
                .expect("valid");
        }
        let scans = finish_all(&mut after_restart);
        let numbered: Vec<_> = scans
            .iter()
            .map(|s| (s.trace.seq, s.start_time_ns / MS))
            .collect();
        assert_eq!(numbered, [(7, 700), (8, 800), (9, 900)]);
    }

    #[test]
    fn without_encoder_the_oldest_scan_is_released_beyond_max_pending() {
        let mut ingest = ingest(IngestConfig {
            max_pending_scans: 2,
            ..IngestConfig::default()
        });
        for t in [0, 100, 200] {
            ingest
                .push_packet(&packet(t * MS, &[valid(0)]))
                .expect("valid");
        }
        assert_eq!(ingest.pending_scans(), 2);
        assert!(!ingest.scan_ready());
        ingest
            .push_packet(&packet(300 * MS, &[valid(0)]))
            .expect("valid");
        assert_eq!(ingest.pending_scans(), 3);
        let released = take_all(&mut ingest);
        assert_eq!(released.len(), 1);
        assert_eq!(released[0].trace.seq, 0);
        assert_eq!(released[0].flags, scan_flags::NO_ENCODER);
        assert_eq!(released[0].points()[0].rotor_angle, 0.0);
        assert_eq!(ingest.pending_scans(), 2);
        assert!(!ingest.scan_ready());
    }

    #[test]
    fn release_pending_readies_closed_scans_with_extrapolated_angles() {
        let mut ingest = ingest(IngestConfig::default());
        // 1 rad/s until 10 ms; the encoder then goes silent.
        push_encoder(&mut ingest, &encoder_at_angle(0, 0.0));
        push_encoder(&mut ingest, &encoder_at_angle(10 * MS, 0.01));
        for t in [5, 15, 50, 150] {
            ingest
                .push_packet(&packet(t * MS, &[valid(0)]))
                .expect("valid");
        }
        assert!(!ingest.scan_ready());
        ingest.release_pending();
        let scans = take_all(&mut ingest);
        assert_eq!(scans.len(), 1, "the open scan stays");
        let scan = &scans[0];
        assert_ne!(scan.flags & scan_flags::ROTOR_EXTRAPOLATED, 0);
        let angles: Vec<_> = scan.points().iter().map(|p| p.rotor_angle).collect();
        let expected = [0.005, 0.015, 0.03]; // the last held after 20 ms of extrapolation
        for (angle, expected) in angles.iter().zip(expected) {
            assert!((f64::from(*angle) - expected).abs() < 1e-5, "{angles:?}");
        }
    }

    #[test]
    fn a_packet_without_points_closes_the_scan_by_its_time() {
        let mut ingest = ingest(IngestConfig::default());
        ingest
            .push_packet(&packet(50 * MS, &[valid(0)]))
            .expect("valid");
        assert_eq!(ingest.pending_scans(), 0);
        ingest.push_packet(&packet(100 * MS, &[])).expect("valid");
        assert_eq!(ingest.pending_scans(), 1);
        assert_eq!(
            finish_all(&mut ingest).len(),
            1,
            "no scan for the empty period"
        );
    }

    #[test]
    fn a_caller_that_never_takes_loses_points_only_into_the_counters() {
        let mut ingest = ingest(IngestConfig {
            max_pending_scans: 1,
            ..IngestConfig::default()
        });
        // Three buffers: the fourth and fifth scans find none.
        let mut pushed = 0;
        for t in [0, 100, 200, 300, 400] {
            ingest
                .push_packet(&packet(t * MS, &[valid(0), valid(1)]))
                .expect("valid");
            pushed += 2;
        }
        let scans = finish_all(&mut ingest);
        let seqs: Vec<_> = scans.iter().map(|s| s.trace.seq).collect();
        assert_eq!(seqs, [0, 1, 2]);
        assert_eq!(scans[0].dropped_overflow, 4);
        assert_ne!(scans[0].flags & scan_flags::OVERFLOW, 0);
        let accounted: u32 = scans.iter().map(|s| s.len + s.dropped_overflow).sum();
        assert_eq!(accounted, pushed);
    }

    #[test]
    fn the_hot_path_does_not_allocate() {
        let mut ingest = ingest(IngestConfig {
            max_pending_scans: 2,
            ..IngestConfig::default()
        });
        let packets: Vec<_> = (0..120)
            .map(|i| {
                let points: Vec<_> = (0..300)
                    .map(|j| match j % 7 {
                        0 => point(f32::NAN, 0.0, 0.0, j * 10_000),
                        1 => point(0.0, 0.0, 0.0, j * 10_000),
                        _ => point(3.0, -(j as f32) * 0.1, 1.0, (300 - j) * 10_000),
                    })
                    .collect();
                packet(i * 4 * MS, &points)
            })
            .collect();
        let encoders: Vec<_> = (0..60)
            .map(|i| encoder_at_angle(i * 2_500_000, i as f64 * 0.01))
            .collect();
        let mut scan = bytemuck::zeroed_box::<aeos_types::LidarScan>();
        let mut encoder_out = aeos_types::Encoder {
            trace: packets[0].trace,
            time_ns: 0,
            angle: 0.0,
            velocity: 0.0,
        };
        let mut taken = 0;
        let allocations = allocations_during(|| {
            // The encoder stops at 150 ms: later scans are released by the pending limit,
            // then by release_pending and finish.
            for (i, p) in packets.iter().enumerate() {
                for e in encoders.iter().skip(i * 2).take(2) {
                    ingest.push_encoder(e, &mut encoder_out).expect("valid");
                }
                ingest.push_packet(p).expect("valid");
                while ingest.take_scan(&mut scan) {
                    taken += 1;
                }
            }
            ingest.release_pending();
            while ingest.take_scan(&mut scan) {
                taken += 1;
            }
            ingest.finish();
            while ingest.take_scan(&mut scan) {
                taken += 1;
            }
        });
        assert_eq!(taken, 5);
        assert_eq!(allocations, 0);
    }
}
