//! The sliding local map: recent registered scans in the world frame.

use std::collections::VecDeque;

use aeos_types::RegisteredScan;

use crate::{PanoramaConfig, PanoramaError};

/// Where one scan's points sit in the ring.
#[derive(Debug, Clone, Copy)]
struct ScanSpan {
    time_ns: u64,
    len: usize,
}

/// What happened to one pushed scan.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PushOutcome {
    /// Points stored.
    pub accepted_points: usize,
    /// NaN or infinite points skipped.
    pub non_finite_points: usize,
    /// Finite points dropped because the scan alone exceeds `max_points` (the oldest of
    /// the scan are dropped).
    pub truncated_points: usize,
    /// Older scans dropped from the map, by the time window or the capacities.
    pub evicted_scans: usize,
    /// The scan was older than the time window before the newest scan and was not stored.
    pub stale: bool,
}

/// Running totals since construction.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LocalMapCounters {
    pub scans_pushed: u64,
    pub non_finite_points: u64,
    pub truncated_points: u64,
    pub evicted_scans: u64,
    pub stale_scans: u64,
}

/// A sliding window of recent registered scans in the world frame, bounded by a time
/// window and by point and scan capacities. Storage is a preallocated ring of points in
/// arrival order; pushing a scan allocates nothing.
#[derive(Debug)]
pub struct LocalMap {
    time_window_ns: u64,
    max_scans: usize,
    point_stride: usize,
    points_in_world: Box<[[f32; 3]]>,
    /// Ring index of the oldest point.
    head: usize,
    len: usize,
    scans: VecDeque<ScanSpan>,
    newest_time_ns: Option<u64>,
    counters: LocalMapCounters,
}

impl LocalMap {
    pub fn new(config: &PanoramaConfig) -> Result<Self, PanoramaError> {
        config.validate()?;
        Ok(Self {
            time_window_ns: config.time_window_ns(),
            max_scans: config.max_scans,
            point_stride: config.point_stride,
            points_in_world: vec![[0.0; 3]; config.max_points].into_boxed_slice(),
            head: 0,
            len: 0,
            scans: VecDeque::with_capacity(config.max_scans),
            newest_time_ns: None,
            counters: LocalMapCounters::default(),
        })
    }

    /// Adds a scan's finite points, dropping the scans that fall out of the time window or
    /// do not leave room. A scan older than the window before the newest scan is rejected.
    pub fn push_scan(&mut self, scan: &RegisteredScan) -> PushOutcome {
        let mut outcome = PushOutcome::default();
        self.counters.scans_pushed += 1;
        if let Some(newest) = self.newest_time_ns {
            if scan.time_ns.saturating_add(self.time_window_ns) < newest {
                self.counters.stale_scans += 1;
                outcome.stale = true;
                tracing::warn!(
                    scan_time_ns = scan.time_ns,
                    newest_time_ns = newest,
                    "registered scan older than the local-map window; skipped"
                );
                return outcome;
            }
        }
        let newest = self
            .newest_time_ns
            .map_or(scan.time_ns, |t| t.max(scan.time_ns));
        self.newest_time_ns = Some(newest);
        outcome.evicted_scans += self.expire(newest);

        let is_finite =
            |p: &&aeos_types::WorldPoint| p.x.is_finite() && p.y.is_finite() && p.z.is_finite();
        let finite = scan.points().iter().filter(is_finite).count();
        outcome.non_finite_points = scan.points().len() - finite;
        let stride = self.point_stride;
        let strided = finite.div_ceil(stride);
        let capacity = self.points_in_world.len();
        let kept = strided.min(capacity);
        outcome.truncated_points = strided - kept;

        while kept > 0
            && !self.scans.is_empty()
            && (self.scans.len() >= self.max_scans || capacity - self.len < kept)
        {
            self.drop_oldest_scan();
            outcome.evicted_scans += 1;
        }

        if kept > 0 {
            let mut tail = (self.head + self.len) % capacity;
            for p in scan
                .points()
                .iter()
                .filter(is_finite)
                .step_by(stride)
                .skip(outcome.truncated_points)
            {
                self.points_in_world[tail] = [p.x, p.y, p.z];
                tail += 1;
                if tail == capacity {
                    tail = 0;
                }
            }
            self.len += kept;
            self.scans.push_back(ScanSpan {
                time_ns: scan.time_ns,
                len: kept,
            });
        }
        outcome.accepted_points = kept;

        self.counters.non_finite_points += outcome.non_finite_points as u64;
        self.counters.truncated_points += outcome.truncated_points as u64;
        if outcome.non_finite_points > 0 {
            tracing::debug!(
                count = outcome.non_finite_points,
                "non-finite points skipped"
            );
        }
        if outcome.truncated_points > 0 {
            tracing::warn!(
                dropped = outcome.truncated_points,
                max_points = capacity,
                "registered scan larger than the local map; its oldest points dropped"
            );
        }
        outcome
    }

    /// Drops the scans older than the time window before `now_ns`; returns how many.
    pub fn expire(&mut self, now_ns: u64) -> usize {
        let mut dropped = 0;
        while let Some(oldest) = self.scans.front() {
            if oldest.time_ns.saturating_add(self.time_window_ns) >= now_ns {
                break;
            }
            self.drop_oldest_scan();
            dropped += 1;
        }
        dropped
    }

    fn drop_oldest_scan(&mut self) {
        if let Some(span) = self.scans.pop_front() {
            self.head = (self.head + span.len) % self.points_in_world.len();
            self.len -= span.len;
            self.counters.evicted_scans += 1;
        }
    }

    /// The points, oldest first, as the two halves of the ring (the second may be empty).
    pub fn points_in_world(&self) -> (&[[f32; 3]], &[[f32; 3]]) {
        let capacity = self.points_in_world.len();
        let end = self.head + self.len;
        if end <= capacity {
            (&self.points_in_world[self.head..end], &[])
        } else {
            (
                &self.points_in_world[self.head..],
                &self.points_in_world[..end - capacity],
            )
        }
    }

    /// The point at `index` in the order of [`points_in_world`](Self::points_in_world).
    #[inline]
    pub fn point_in_world(&self, index: usize) -> Option<[f32; 3]> {
        if index >= self.len {
            return None;
        }
        let capacity = self.points_in_world.len();
        let slot = self.head + index;
        Some(
            self.points_in_world[if slot >= capacity {
                slot - capacity
            } else {
                slot
            }],
        )
    }

    pub fn point_count(&self) -> usize {
        self.len
    }

    pub fn scan_count(&self) -> usize {
        self.scans.len()
    }

    /// Time stamps of the scans held, oldest first.
    pub fn scan_times_ns(&self) -> impl Iterator<Item = u64> + '_ {
        self.scans.iter().map(|s| s.time_ns)
    }

    pub fn newest_time_ns(&self) -> Option<u64> {
        self.newest_time_ns
    }

    pub fn counters(&self) -> LocalMapCounters {
        self.counters
    }

    pub fn clear(&mut self) {
        self.scans.clear();
        self.head = 0;
        self.len = 0;
        self.newest_time_ns = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeos_types::WorldPoint;

    const SECOND: u64 = 1_000_000_000;

    fn scan_of(time_ns: u64, points: &[[f32; 3]]) -> Box<RegisteredScan> {
        let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
        scan.time_ns = time_ns;
        scan.len = points.len() as u32;
        for (slot, p) in scan.points.iter_mut().zip(points) {
            *slot = WorldPoint {
                x: p[0],
                y: p[1],
                z: p[2],
                intensity: 0.0,
            };
        }
        scan
    }

    /// `n` points tagged with the scan number in x and their index in y.
    fn tagged_points(scan_number: usize, n: usize) -> Vec<[f32; 3]> {
        (0..n)
            .map(|i| [scan_number as f32, i as f32, 1.0])
            .collect()
    }

    fn all_points(map: &LocalMap) -> Vec<[f32; 3]> {
        let (a, b) = map.points_in_world();
        a.iter().chain(b).copied().collect()
    }

    /// A 1 s window that keeps every point.
    fn map_with(max_points: usize, max_scans: usize) -> LocalMap {
        let config = PanoramaConfig {
            max_points,
            max_scans,
            time_window_s: 1.0,
            point_stride: 1,
            ..Default::default()
        };
        LocalMap::new(&config).expect("valid config")
    }

    #[test]
    fn point_stride_keeps_every_nth_finite_point() {
        let config = PanoramaConfig {
            point_stride: 4,
            ..Default::default()
        };
        let mut map = LocalMap::new(&config).expect("valid config");
        let mut points = tagged_points(0, 10);
        points[1] = [f32::NAN, 0.0, 0.0];
        let outcome = map.push_scan(&scan_of(0, &points));
        // The finite points are indices 0, 2..=9; every 4th of those: 0, 5, 9.
        assert_eq!(outcome.non_finite_points, 1);
        assert_eq!(outcome.accepted_points, 3);
        let kept: Vec<f32> = all_points(&map).iter().map(|p| p[1]).collect();
        assert_eq!(kept, vec![0.0, 5.0, 9.0]);
    }

    #[test]
    fn time_window_drops_old_scans() {
        let mut map = map_with(10_000, 64);
        for k in 0..25 {
            map.push_scan(&scan_of(k * SECOND / 10, &tagged_points(k as usize, 10)));
        }
        // Newest at 2.4 s: scans at 1.4 s ..= 2.4 s remain (11 of them).
        let times: Vec<u64> = map.scan_times_ns().collect();
        assert_eq!(times.first(), Some(&(14 * SECOND / 10)));
        assert_eq!(times.last(), Some(&(24 * SECOND / 10)));
        assert_eq!(map.scan_count(), 11);
        assert_eq!(map.point_count(), 110);
        assert!(all_points(&map).iter().all(|p| p[0] >= 14.0));
        assert_eq!(map.expire(3 * SECOND), 6);
        assert!(all_points(&map).iter().all(|p| p[0] >= 20.0));
    }

    #[test]
    fn point_cap_drops_oldest_scans_and_keeps_order_across_the_ring_wrap() {
        let mut map = map_with(1000, 64);
        for k in 0..12 {
            let outcome = map.push_scan(&scan_of(k, &tagged_points(k as usize, 300)));
            assert_eq!(outcome.accepted_points, 300);
            assert!(map.point_count() <= 1000);
        }
        // 3 scans of 300 fit in 1000: scans 9, 10, 11, in order, every point intact.
        assert_eq!(map.scan_count(), 3);
        let expected: Vec<[f32; 3]> = (9..12).flat_map(|k| tagged_points(k, 300)).collect();
        assert_eq!(all_points(&map), expected);
        let by_index: Vec<[f32; 3]> = (0..map.point_count())
            .filter_map(|i| map.point_in_world(i))
            .collect();
        assert_eq!(by_index, expected);
        assert_eq!(map.point_in_world(map.point_count()), None);
        let (_, wrapped) = map.points_in_world();
        assert!(
            !wrapped.is_empty(),
            "the test should exercise the ring wrap"
        );
    }

    #[test]
    fn scan_cap_drops_oldest_scans() {
        let mut map = map_with(1000, 4);
        for k in 0..10 {
            map.push_scan(&scan_of(k, &tagged_points(k as usize, 5)));
        }
        assert_eq!(map.scan_count(), 4);
        assert_eq!(map.scan_times_ns().collect::<Vec<_>>(), vec![6, 7, 8, 9]);
        assert_eq!(map.counters().evicted_scans, 6);
    }

    #[test]
    fn non_finite_points_are_skipped_and_counted() {
        let mut map = map_with(1000, 64);
        let points = [
            [1.0, 2.0, 3.0],
            [f32::NAN, 0.0, 0.0],
            [4.0, 5.0, 6.0],
            [0.0, f32::INFINITY, 0.0],
            [0.0, 0.0, f32::NEG_INFINITY],
        ];
        let outcome = map.push_scan(&scan_of(0, &points));
        assert_eq!(outcome.accepted_points, 2);
        assert_eq!(outcome.non_finite_points, 3);
        assert_eq!(map.counters().non_finite_points, 3);
        assert_eq!(all_points(&map), vec![[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]]);
    }

    #[test]
    fn scan_larger_than_the_map_keeps_its_newest_points() {
        let mut map = map_with(100, 64);
        map.push_scan(&scan_of(0, &tagged_points(0, 50)));
        let outcome = map.push_scan(&scan_of(1, &tagged_points(1, 250)));
        assert_eq!(outcome.accepted_points, 100);
        assert_eq!(outcome.truncated_points, 150);
        assert_eq!(outcome.evicted_scans, 1);
        assert_eq!(all_points(&map), tagged_points(1, 250)[150..].to_vec());
    }

    #[test]
    fn stale_scan_is_rejected() {
        let mut map = map_with(100, 64);
        map.push_scan(&scan_of(5 * SECOND, &tagged_points(0, 10)));
        let outcome = map.push_scan(&scan_of(3 * SECOND, &tagged_points(1, 10)));
        assert!(outcome.stale);
        assert_eq!(map.point_count(), 10);
        assert_eq!(map.counters().stale_scans, 1);
    }

    #[test]
    fn pushing_reuses_the_preallocated_storage() {
        let mut map = map_with(1000, 8);
        let storage = map.points_in_world.as_ptr();
        let scans_capacity = map.scans.capacity();
        for k in 0..100 {
            map.push_scan(&scan_of(k, &tagged_points(k as usize, 170)));
        }
        assert_eq!(map.points_in_world.as_ptr(), storage);
        assert_eq!(map.scans.capacity(), scans_capacity);
    }
}
