//! Host-from-MCU time: an NTP-style four-timestamp exchange and a filter over a sliding
//! window of exchanges.
//!
//! Each exchange gives `t1` (host, request sent), `t2` (MCU, request received), `t3` (MCU,
//! reply sent) and `t4` (host, reply received). Its offset `host − mcu` at the MCU midpoint
//! `(t2 + t3) / 2` is `((t1 − t2) + (t4 − t3)) / 2`, wrong by half the difference of the two
//! one-way delays, so by at most half its round trip `(t4 − t1) − (t3 − t2)`.
//!
//! The filter keeps the last `window` exchanges (default 128: 25.6 s at 5 Hz), splits them
//! into blocks of [`BLOCK`] consecutive exchanges (fewer while the window fills) and keeps each block's minimum-round-trip
//! exchange (queueing delays only ever add, so the fastest exchange is the most symmetric).
//! A least-squares line `offset = a + b · mcu_time` through those minima gives the drift `b`
//! (the MCU crystal's skew); the intercept is their weighted mean along that slope, weighted
//! by `1 / (excess round trip + 20 µs)²` so that the window's fastest exchanges dominate.
//! Until the minima span `min_skew_span_ns` the skew is 0 and the offset is that of the
//! fastest exchange. An exchange that disagrees with the model by more than `reset_after_ns`
//! means the MCU's time base jumped (a reboot): the window restarts from it.

/// Largest window.
pub const MAX_WINDOW: usize = 128;
/// Exchanges per block; the filter uses each block's minimum-round-trip exchange.
pub const BLOCK: usize = 8;
/// Added to each block minimum's excess round trip when weighting the intercept (ns).
const EXCESS_FLOOR_NS: f64 = 20_000.0;

/// Settings of [`ClockSync`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClockSyncConfig {
    /// Exchanges kept (2..=[`MAX_WINDOW`]).
    pub window: usize,
    /// Exchanges with a longer round trip are rejected (ns).
    pub max_rtt_ns: u64,
    /// Shortest span of MCU time over which a skew is fitted (ns).
    pub min_skew_span_ns: u64,
    /// Largest plausible skew; a fit beyond it is clamped (parts per million).
    pub max_skew_ppm: f64,
    /// An exchange further than this from the model restarts the window (ns).
    pub reset_after_ns: u64,
}

impl Default for ClockSyncConfig {
    fn default() -> Self {
        Self {
            window: 128,
            max_rtt_ns: 20_000_000,
            min_skew_span_ns: 3_000_000_000,
            max_skew_ppm: 500.0,
            reset_after_ns: 20_000_000,
        }
    }
}

/// One request/reply exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SyncSample {
    /// Host time the request was sent (ns).
    pub t1_host_ns: u64,
    /// MCU time the request was received (µs).
    pub t2_mcu_us: u64,
    /// MCU time the reply was sent (µs).
    pub t3_mcu_us: u64,
    /// Host time the reply was received (ns).
    pub t4_host_ns: u64,
}

impl SyncSample {
    /// Round trip less the MCU's turnaround, ns; `None` when the stamps are inconsistent.
    pub fn rtt_ns(&self) -> Option<i64> {
        let host = i128::from(self.t4_host_ns) - i128::from(self.t1_host_ns);
        let mcu = (i128::from(self.t3_mcu_us) - i128::from(self.t2_mcu_us)) * 1000;
        let rtt = host - mcu;
        (host >= 0 && mcu >= 0 && rtt >= 0)
            .then(|| i64::try_from(rtt).ok())
            .flatten()
    }

    /// MCU time of the midpoint, ns.
    fn mcu_mid_ns(&self) -> i128 {
        (i128::from(self.t2_mcu_us) + i128::from(self.t3_mcu_us)) * 500
    }

    /// `host − mcu` at the midpoint, ns.
    pub fn offset_ns(&self) -> i128 {
        let host = i128::from(self.t1_host_ns) + i128::from(self.t4_host_ns);
        let mcu = (i128::from(self.t2_mcu_us) + i128::from(self.t3_mcu_us)) * 1000;
        (host - mcu) / 2
    }
}

/// What [`ClockSync::add`] did with an exchange.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SyncOutcome {
    Accepted,
    /// Inconsistent stamps (reply before request, MCU turnaround negative).
    RejectedInvalid,
    /// Round trip beyond `max_rtt_ns`.
    RejectedRtt {
        rtt_ns: i64,
    },
    /// The exchange disagreed with the model by `jump_ns`: the window restarted from it.
    Reset {
        jump_ns: i64,
    },
}

#[derive(Debug, Clone, Copy, Default)]
struct Stored {
    x: i128,
    y: i128,
    rtt: i64,
}

/// The fitted line, relative to a reference exchange for precision.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Model {
    x_ref: i128,
    y_ref: i128,
    /// Offset at `x_ref`, ns, relative to `y_ref`.
    a: f64,
    /// Skew: d(offset)/d(mcu time).
    b: f64,
    /// Half the largest round trip among the exchanges used (ns).
    bound_ns: i64,
    /// Exchanges used.
    used: usize,
}

impl Model {
    fn offset_at(&self, x: i128) -> i128 {
        let dx = (x - self.x_ref) as f64;
        self.y_ref + (self.a + self.b * dx).round() as i128
    }
}

/// Counters of [`ClockSync`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ClockSyncCounters {
    pub accepted: u64,
    pub rejected: u64,
    pub resets: u64,
    pub skew_clamped: u64,
}

/// The offset and skew estimator; see the module documentation.
#[derive(Debug, Clone)]
pub struct ClockSync {
    config: ClockSyncConfig,
    samples: [Stored; MAX_WINDOW],
    head: usize,
    len: usize,
    model: Option<Model>,
    counters: ClockSyncCounters,
}

impl ClockSync {
    /// `config.window` is clamped to `2..=MAX_WINDOW`.
    pub fn new(mut config: ClockSyncConfig) -> Self {
        config.window = config.window.clamp(2, MAX_WINDOW);
        Self {
            config,
            samples: [Stored::default(); MAX_WINDOW],
            head: 0,
            len: 0,
            model: None,
            counters: ClockSyncCounters::default(),
        }
    }

    pub fn config(&self) -> &ClockSyncConfig {
        &self.config
    }

    pub fn counters(&self) -> &ClockSyncCounters {
        &self.counters
    }

    /// Whether at least one exchange has been accepted since the last reset.
    pub fn is_synced(&self) -> bool {
        self.model.is_some()
    }

    /// Forgets every exchange (the MCU rebooted).
    pub fn reset(&mut self) {
        self.len = 0;
        self.head = 0;
        self.model = None;
    }

    /// Exchanges in the window.
    pub fn sample_count(&self) -> usize {
        self.len
    }

    /// The estimated skew of the MCU clock against the host's, ppm (host runs faster by
    /// this much when positive: offset grows with time).
    pub fn skew_ppm(&self) -> Option<f64> {
        self.model.map(|m| m.b * 1e6)
    }

    /// The error bound of the estimate at the window: half the largest round trip among the
    /// exchanges used (ns). It holds when the delays' asymmetry is within each round trip,
    /// which it always is; the typical error is much smaller.
    pub fn error_bound_ns(&self) -> Option<i64> {
        self.model.map(|m| m.bound_ns)
    }

    /// Host time (ns) of an MCU time (µs); `None` before the first exchange.
    pub fn to_host_ns(&self, mcu_us: u64) -> Option<u64> {
        let m = self.model?;
        let x = i128::from(mcu_us) * 1000;
        u64::try_from(x + m.offset_at(x)).ok()
    }

    /// Adds one exchange and refits.
    pub fn add(&mut self, s: SyncSample) -> SyncOutcome {
        let Some(rtt) = s.rtt_ns() else {
            self.counters.rejected += 1;
            return SyncOutcome::RejectedInvalid;
        };
        if rtt as u64 > self.config.max_rtt_ns {
            self.counters.rejected += 1;
            return SyncOutcome::RejectedRtt { rtt_ns: rtt };
        }
        let stored = Stored {
            x: s.mcu_mid_ns(),
            y: s.offset_ns(),
            rtt,
        };
        let mut outcome = SyncOutcome::Accepted;
        if let Some(m) = self.model {
            let jump = stored.y - m.offset_at(stored.x);
            if jump.unsigned_abs() > u128::from(self.config.reset_after_ns) {
                self.reset();
                self.counters.resets += 1;
                outcome = SyncOutcome::Reset {
                    jump_ns: i64::try_from(jump).unwrap_or(i64::MAX),
                };
            }
        }
        self.counters.accepted += 1;
        let window = self.config.window;
        if self.len < window {
            self.samples[(self.head + self.len) % window] = stored;
            self.len += 1;
        } else {
            self.samples[self.head] = stored;
            self.head = (self.head + 1) % window;
        }
        self.refit(stored);
        outcome
    }

    fn refit(&mut self, newest: Stored) {
        let window = self.config.window;
        let at = |i: usize| self.samples[(self.head + i) % window];
        // The minimum-round-trip exchange of each block of BLOCK consecutive exchanges.
        // Blocks shrink while the window fills, so that there are about 8 points.
        let block = (self.len / 8).clamp(1, BLOCK);
        let mut points = [Stored::default(); MAX_WINDOW];
        let mut n = 0;
        let mut start = 0;
        while start < self.len {
            let end = (start + block).min(self.len);
            let mut best = at(start);
            for i in start + 1..end {
                if at(i).rtt < best.rtt {
                    best = at(i);
                }
            }
            points[n] = best;
            n += 1;
            start = end;
        }
        let points = &points[..n];
        let (x_ref, y_ref) = (newest.x, newest.y);
        let rel = |s: &Stored| ((s.x - x_ref) as f64, (s.y - y_ref) as f64);
        let worst = points.iter().map(|s| s.rtt).max().unwrap_or(0);
        let (x_min, x_max) = points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |m, s| {
                let x = rel(s).0;
                (m.0.min(x), m.1.max(x))
            });
        let (mut a, mut b);
        if n >= 2 && x_max - x_min >= self.config.min_skew_span_ns as f64 {
            let k = n as f64;
            let (mx, my) = points.iter().fold((0.0, 0.0), |m, s| {
                let (x, y) = rel(s);
                (m.0 + x / k, m.1 + y / k)
            });
            let (sxx, sxy) = points.iter().fold((0.0, 0.0), |m, s| {
                let (x, y) = rel(s);
                (m.0 + (x - mx) * (x - mx), m.1 + (x - mx) * (y - my))
            });
            b = sxy / sxx;
            let max_b = self.config.max_skew_ppm * 1e-6;
            if !(b.abs() <= max_b) {
                self.counters.skew_clamped += 1;
                b = if b.is_nan() {
                    0.0
                } else {
                    b.clamp(-max_b, max_b)
                };
            }
            // The intercept from the block minima again, now weighted toward the smallest
            // round trips (the line's slope stays the unweighted fit's).
            let rtt_min = points.iter().map(|s| s.rtt).min().unwrap_or(0);
            let (mut sw, mut sa) = (0.0, 0.0);
            for s in points {
                let (x, y) = rel(s);
                let e = (s.rtt - rtt_min) as f64 + EXCESS_FLOOR_NS;
                let w = 1.0 / (e * e);
                sw += w;
                sa += w * (y - b * x);
            }
            a = if sw > 0.0 { sa / sw } else { my - b * mx };
        } else {
            // No slope yet: the minimum-round-trip exchange alone.
            b = 0.0;
            a = 0.0;
            if let Some(best) = points.iter().min_by_key(|s| s.rtt) {
                a = rel(best).1;
            }
        }
        if !a.is_finite() {
            a = 0.0;
            b = 0.0;
        }
        self.model = Some(Model {
            x_ref,
            y_ref,
            a,
            b,
            bound_ns: worst / 2,
            used: n,
        });
        tracing::trace!(used = n, a, skew_ppm = b * 1e6, "clock sync refit");
    }

    /// Exchanges used in the last fit.
    pub fn used_in_fit(&self) -> usize {
        self.model.map_or(0, |m| m.used)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeos_sim::SimRng;

    /// An MCU clock: `mcu_ns = offset + true · (1 + skew)`.
    #[derive(Clone, Copy)]
    struct Clock {
        offset_ns: f64,
        skew: f64,
    }

    impl Clock {
        fn mcu_us(&self, true_ns: u64) -> u64 {
            ((self.offset_ns + true_ns as f64 * (1.0 + self.skew)) / 1000.0).floor() as u64
        }
    }

    /// Exchanges every `period` with one-way delays `base + exponential(mean)` per
    /// direction (asymmetric in both base and spread); measures the mapping error at many
    /// points after 30 s, returns the worst and the mean error in ns.
    fn run(
        clock: Clock,
        seed: u64,
        period_ns: u64,
        seconds: u64,
        sync: &mut ClockSync,
    ) -> (f64, f64) {
        let mut rng = SimRng::new(seed);
        let mut exp = |mean: f64| -mean * (1.0 - rng.uniform()).ln();
        let mut t = 5_000_000_000u64;
        let end = t + seconds * 1_000_000_000;
        let mut worst = 0.0f64;
        let mut checked = 0;
        let mut sum = 0.0;
        while t < end {
            let down = 100_000.0 + exp(100_000.0);
            let turn = 15_000.0;
            let up = 130_000.0 + exp(200_000.0);
            let t2_true = t + down as u64;
            let t3_true = t2_true + turn as u64;
            let t4 = t3_true + up as u64;
            let s = SyncSample {
                t1_host_ns: t,
                t2_mcu_us: clock.mcu_us(t2_true),
                t3_mcu_us: clock.mcu_us(t3_true),
                t4_host_ns: t4,
            };
            let outcome = sync.add(s);
            assert!(
                matches!(outcome, SyncOutcome::Accepted),
                "{outcome:?} at {t}"
            );
            if t > 5_000_000_000 + 30_000_000_000 {
                // Check the mapping over the next period (where it is used).
                for k in 0..10 {
                    let q = t4 + k * period_ns / 10;
                    let mcu = clock.mcu_us(q);
                    // The true host time of that MCU microsecond's start.
                    let truth =
                        ((mcu as f64 * 1000.0 - clock.offset_ns) / (1.0 + clock.skew)).ceil();
                    let got = sync.to_host_ns(mcu).unwrap() as f64;
                    worst = worst.max((got - truth).abs());
                    sum += got - truth;
                    checked += 1;
                }
            }
            t += period_ns;
        }
        assert!(checked > 100);
        (worst, sum / checked as f64)
    }

    #[test]
    fn recovers_offset_and_50_ppm_skew_within_75_us() {
        for (seed, skew_ppm, offset_s) in [(1, 50.0, -3.7), (2, -50.0, 1234.5), (3, 20.0, 0.0)] {
            let clock = Clock {
                offset_ns: offset_s * 1e9,
                skew: skew_ppm * 1e-6,
            };
            let mut sync = ClockSync::new(ClockSyncConfig::default());
            let (worst, mean) = run(clock, seed, 200_000_000, 120, &mut sync);
            let est = sync.skew_ppm().unwrap();
            // The offset host − mcu changes by −skew/(1+skew) per unit MCU time.
            let want = -skew_ppm / (1.0 + skew_ppm * 1e-6);
            eprintln!(
                "seed {seed}: skew {skew_ppm} ppm, estimated {est:.2} ppm (want {want:.2}), \
                 worst mapping error {:.1} us, mean {:.1} us, bound {} us",
                worst / 1e3,
                mean / 1e3,
                sync.error_bound_ns().unwrap() / 1000
            );
            assert!(worst < 75_000.0, "worst error {worst} ns");
            // The mean error is the unobservable half-asymmetry of the minimum delays,
            // (130 − 100) / 2 = 15 µs.
            assert!((mean - 15_000.0).abs() < 10_000.0, "mean error {mean} ns");
            assert!((est - want).abs() < 10.0, "skew {est} vs {want}");
            assert!(worst <= sync.error_bound_ns().unwrap() as f64);
        }
    }

    #[test]
    fn without_the_skew_fit_a_50_ppm_clock_drifts_beyond_the_bound() {
        // The skew fit is what keeps the error small: with it disabled (span never long
        // enough) the same exchanges give a worse error.
        let clock = Clock {
            offset_ns: 7e9,
            skew: 50e-6,
        };
        let config = ClockSyncConfig {
            min_skew_span_ns: u64::MAX,
            ..ClockSyncConfig::default()
        };
        let mut sync = ClockSync::new(config);
        let (worst, _) = run(clock, 1, 200_000_000, 60, &mut sync);
        assert!(worst > 50_000.0, "worst error {worst} ns");
        assert_eq!(sync.skew_ppm(), Some(0.0));
    }

    #[test]
    fn rejects_bad_exchanges_and_restarts_after_a_jump() {
        let mut sync = ClockSync::new(ClockSyncConfig::default());
        assert_eq!(sync.to_host_ns(5), None);
        let ok = SyncSample {
            t1_host_ns: 1_000_000,
            t2_mcu_us: 10_000,
            t3_mcu_us: 10_010,
            t4_host_ns: 1_500_000,
        };
        assert_eq!(sync.add(ok), SyncOutcome::Accepted);
        // host − mcu = (1.0 ms + 1.5 ms)/2 − 10.005 ms = −8.755 ms.
        assert_eq!(sync.to_host_ns(10_005), Some(1_250_000));
        assert_eq!(sync.error_bound_ns(), Some(245_000));
        let reversed = SyncSample {
            t4_host_ns: 900_000,
            ..ok
        };
        assert_eq!(sync.add(reversed), SyncOutcome::RejectedInvalid);
        let slow = SyncSample {
            t4_host_ns: 100_000_000,
            ..ok
        };
        assert!(matches!(sync.add(slow), SyncOutcome::RejectedRtt { .. }));
        // The MCU rebooted: its clock restarts near 0.
        let rebooted = SyncSample {
            t1_host_ns: 2_000_000_000,
            t2_mcu_us: 100,
            t3_mcu_us: 110,
            t4_host_ns: 2_000_400_000,
        };
        assert!(matches!(sync.add(rebooted), SyncOutcome::Reset { .. }));
        assert_eq!(sync.sample_count(), 1);
        assert_eq!(sync.to_host_ns(105), Some(2_000_200_000));
        assert_eq!(sync.counters().resets, 1);
        assert_eq!(sync.counters().rejected, 2);
    }
}
