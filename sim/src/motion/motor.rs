//! Rotor motor dynamics (the paper's "dynamics simulation node"): a commanded angular
//! velocity takes effect after a fixed delay; the speed then moves toward it at no more than
//! the acceleration limit and never beyond the speed limit. The angle integrates the speed
//! exactly: the motion is a sequence of constant-acceleration segments, kept in a small
//! fixed history so that the angle at any past instant (each LiDAR point's) is exact.

/// Capacity of the queue of commands waiting for their delay to pass.
pub const COMMAND_QUEUE: usize = 64;
/// Segments of history kept for [`Motor::angle_at`]. One advance creates at most
/// `2 · (COMMAND_QUEUE + 1)` segments, so the whole last advance always fits.
pub const SEGMENT_HISTORY: usize = 256;

/// Limits of the rotor motor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorLimits {
    /// Largest angular speed (rad/s).
    pub max_speed: f64,
    /// Largest angular acceleration (rad/s²).
    pub max_accel: f64,
    /// Time from a command to its taking effect (ns).
    pub command_delay_ns: u64,
}

impl Default for MotorLimits {
    fn default() -> Self {
        Self {
            max_speed: 10.0,
            max_accel: 40.0,
            command_delay_ns: 20_000_000,
        }
    }
}

/// A constant-acceleration piece of motion from `t0` (seconds after the motor's epoch).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    t0: f64,
    angle0: f64,
    speed0: f64,
    accel: f64,
}

impl Segment {
    #[inline]
    fn angle(&self, t: f64) -> f64 {
        let tau = t - self.t0;
        self.angle0 + tau * (self.speed0 + 0.5 * self.accel * tau)
    }

    #[inline]
    fn speed(&self, t: f64) -> f64 {
        self.speed0 + self.accel * (t - self.t0)
    }

    /// Whether `next` is the same polynomial continued (so it need not be stored).
    fn continues_as(&self, next: &Segment) -> bool {
        self.accel == next.accel && self.speed(next.t0) == next.speed0
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Pending {
    /// When the command takes effect, seconds after the epoch.
    t: f64,
    speed: f64,
}

/// Pending commands sorted by effect time, a fixed ring buffer.
#[derive(Debug, Clone, Copy)]
struct Queue {
    items: [Pending; COMMAND_QUEUE],
    head: usize,
    len: usize,
}

impl Queue {
    const EMPTY: Queue = Queue {
        items: [Pending { t: 0.0, speed: 0.0 }; COMMAND_QUEUE],
        head: 0,
        len: 0,
    };

    fn get(&self, i: usize) -> Pending {
        self.items[(self.head + i) % COMMAND_QUEUE]
    }

    fn set(&mut self, i: usize, p: Pending) {
        self.items[(self.head + i) % COMMAND_QUEUE] = p;
    }

    fn front(&self) -> Option<Pending> {
        (self.len > 0).then(|| self.get(0))
    }

    fn pop(&mut self) {
        if self.len > 0 {
            self.head = (self.head + 1) % COMMAND_QUEUE;
            self.len -= 1;
        }
    }

    /// Inserts in effect-time order, after commands of the same time; when full, the
    /// oldest pending command is dropped first.
    fn insert(&mut self, p: Pending) {
        if self.len == COMMAND_QUEUE {
            self.pop();
        }
        let mut i = self.len;
        self.len += 1;
        while i > 0 && self.get(i - 1).t > p.t {
            let prev = self.get(i - 1);
            self.set(i, prev);
            i -= 1;
        }
        self.set(i, p);
    }
}

/// The part of the motor that evolves; `Copy`, so that a prediction can run on a copy.
#[derive(Debug, Clone, Copy)]
struct Core {
    /// Current time, seconds after the epoch.
    t: f64,
    angle: f64,
    speed: f64,
    target: f64,
    /// The segment in effect at `t`.
    current: Segment,
    queue: Queue,
}

impl Core {
    /// Runs to `t_end`, calling `emit` with every new (non-continuing) segment.
    fn run(&mut self, limits: &MotorLimits, t_end: f64, mut emit: impl FnMut(Segment)) {
        loop {
            while let Some(c) = self.queue.front() {
                if c.t > self.t {
                    break;
                }
                self.target = c.speed;
                self.queue.pop();
            }
            if self.t >= t_end {
                break;
            }
            let next = self.queue.front().map_or(t_end, |c| c.t.min(t_end));
            let dv = self.target - self.speed;
            let accel = if dv == 0.0 {
                0.0
            } else {
                limits.max_accel.copysign(dv)
            };
            let segment = Segment {
                t0: self.t,
                angle0: self.angle,
                speed0: self.speed,
                accel,
            };
            if !self.current.continues_as(&segment) {
                self.current = segment;
                emit(segment);
            }
            let reach = if dv == 0.0 {
                f64::INFINITY
            } else {
                self.t + dv.abs() / limits.max_accel
            };
            if reach <= next {
                self.t = reach;
                self.speed = self.target;
            } else {
                self.t = next;
                self.speed = self.current.speed(next);
            }
            self.angle = self.current.angle(self.t);
        }
    }
}

/// The rotor motor; see the module documentation.
#[derive(Debug, Clone)]
pub struct Motor {
    limits: MotorLimits,
    /// Time zero of the internal (f64 seconds) clock.
    epoch_ns: u64,
    now_ns: u64,
    core: Core,
    history: [Segment; SEGMENT_HISTORY],
    history_head: usize,
    history_len: usize,
}

impl Motor {
    /// A motor at rest at `angle` at `time_ns`. Panics on non-positive or non-finite limits
    /// (configuration errors).
    pub fn new(limits: MotorLimits, angle: f64, time_ns: u64) -> Self {
        assert!(
            limits.max_speed.is_finite() && limits.max_speed > 0.0,
            "motor max_speed {} must be finite and positive",
            limits.max_speed
        );
        assert!(
            limits.max_accel.is_finite() && limits.max_accel > 0.0,
            "motor max_accel {} must be finite and positive",
            limits.max_accel
        );
        assert!(angle.is_finite(), "motor angle {angle} must be finite");
        let first = Segment {
            t0: 0.0,
            angle0: angle,
            speed0: 0.0,
            accel: 0.0,
        };
        let mut history = [first; SEGMENT_HISTORY];
        history[0] = first;
        Self {
            limits,
            epoch_ns: time_ns,
            now_ns: time_ns,
            core: Core {
                t: 0.0,
                angle,
                speed: 0.0,
                target: 0.0,
                current: first,
                queue: Queue::EMPTY,
            },
            history,
            history_head: 0,
            history_len: 1,
        }
    }

    pub fn limits(&self) -> MotorLimits {
        self.limits
    }

    /// The time the motor has been advanced to.
    pub fn time_ns(&self) -> u64 {
        self.now_ns
    }

    #[inline]
    fn rel(&self, t_ns: u64) -> f64 {
        (t_ns as i128 - self.epoch_ns as i128) as f64 * 1e-9
    }

    /// A speed command given at `time_ns`, taking effect at `time_ns + command_delay_ns`,
    /// clamped to `±max_speed`. A command whose effect time has already passed takes effect
    /// at the start of the next advance (the past is not rewritten). NaN is ignored. At most
    /// [`COMMAND_QUEUE`] commands wait; a further one replaces the oldest waiting.
    pub fn command(&mut self, time_ns: u64, angular_velocity: f64) {
        if angular_velocity.is_nan() {
            tracing::warn!(time_ns, "motor: NaN speed command ignored");
            return;
        }
        let effect = self.rel(time_ns.saturating_add(self.limits.command_delay_ns));
        self.core.queue.insert(Pending {
            t: effect,
            speed: angular_velocity.clamp(-self.limits.max_speed, self.limits.max_speed),
        });
    }

    /// Advances to `time_ns`; an earlier time than the current one is ignored.
    pub fn advance(&mut self, time_ns: u64) {
        if time_ns < self.now_ns {
            return;
        }
        let t_end = self.rel(time_ns);
        let (mut core, limits) = (self.core, self.limits);
        core.run(&limits, t_end, |s| self.push_history(s));
        self.core = core;
        self.now_ns = time_ns;
    }

    fn push_history(&mut self, s: Segment) {
        if self.history_len < SEGMENT_HISTORY {
            self.history[(self.history_head + self.history_len) % SEGMENT_HISTORY] = s;
            self.history_len += 1;
        } else {
            self.history[self.history_head] = s;
            self.history_head = (self.history_head + 1) % SEGMENT_HISTORY;
        }
    }

    /// The unwrapped angle (rad) at the current time.
    pub fn angle(&self) -> f64 {
        self.core.angle
    }

    /// The angular speed (rad/s) at the current time.
    pub fn speed(&self) -> f64 {
        self.core.speed
    }

    /// The speed the motor is moving toward (the last command in effect).
    pub fn target(&self) -> f64 {
        self.core.target
    }

    /// Commands waiting for their delay.
    pub fn pending_commands(&self) -> usize {
        self.core.queue.len
    }

    /// The segment in effect at `t` (seconds after the epoch), `t` not after now; `None`
    /// before the oldest kept segment.
    fn segment_at(&self, t: f64) -> Option<Segment> {
        let at = |i: usize| self.history[(self.history_head + i) % SEGMENT_HISTORY];
        // Number of kept segments starting at or before t.
        let (mut lo, mut hi) = (0, self.history_len);
        while lo < hi {
            let mid = (lo + hi) / 2;
            if at(mid).t0 <= t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        (lo > 0).then(|| at(lo - 1))
    }

    /// The angle at `time_ns` without advancing, exact (the same arithmetic as
    /// [`Motor::advance`]):
    /// - from the start of the oldest kept segment to now: from the segment history, which
    ///   always holds the whole last advance and as many earlier segments as fit in
    ///   [`SEGMENT_HISTORY`] (constant-speed stretches are one segment however many advances
    ///   they span);
    /// - after now: the motion the pending commands will produce with no further command,
    ///   which is exact up to `now + command_delay` for commands given at or after now;
    /// - before the oldest kept segment: that segment's start angle.
    pub fn angle_at(&self, time_ns: u64) -> f64 {
        self.evaluate(time_ns, Segment::angle)
    }

    /// The speed at `time_ns`, by the same rules as [`Motor::angle_at`].
    pub fn speed_at(&self, time_ns: u64) -> f64 {
        self.evaluate(time_ns, Segment::speed)
    }

    fn evaluate(&self, time_ns: u64, f: fn(&Segment, f64) -> f64) -> f64 {
        let t = self.rel(time_ns);
        if time_ns > self.now_ns {
            let mut core = self.core;
            core.run(&self.limits, t, |_| {});
            return f(&core.current, t);
        }
        match self.segment_at(t) {
            Some(s) => f(&s, t),
            None => {
                let oldest = self.history[self.history_head];
                f(&oldest, oldest.t0)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SimRng;

    const MS: u64 = 1_000_000;

    #[test]
    fn step_reaches_target_after_delay_plus_ramp() {
        let limits = MotorLimits::default();
        let mut m = Motor::new(limits, 0.5, 1_000 * MS);
        m.command(1_000 * MS, 8.0);
        m.advance(1_000 * MS + 19 * MS);
        assert_eq!(m.speed(), 0.0, "command acts before its delay");
        assert_eq!(m.angle(), 0.5);
        m.advance(1_000 * MS + 21 * MS);
        assert!((m.speed() - 40.0 * 1e-3).abs() < 1e-12, "{}", m.speed());
        // 8 / 40 = 0.2 s ramp after the 20 ms delay.
        let reach = 1_000 * MS + 20 * MS + 200 * MS;
        m.advance(reach - 1);
        assert!(
            m.speed() < 8.0 && m.speed() > 8.0 - 40.0 * 2e-9,
            "{}",
            m.speed()
        );
        m.advance(reach);
        assert!((m.speed() - 8.0).abs() < 1e-12, "{}", m.speed());
        m.advance(reach + 500 * MS);
        assert_eq!(m.speed(), 8.0);
        // Exact angles: ½·40·0.2² = 0.8 rad during the ramp, then 8 rad/s.
        let expect = 0.5 + 0.8 + 8.0 * 0.5;
        assert!(
            (m.angle() - expect).abs() < 1e-12,
            "{} vs {expect}",
            m.angle()
        );
        assert!((m.angle_at(reach) - 1.3).abs() < 1e-12);
        assert!((m.angle_at(1_000 * MS + 20 * MS) - 0.5).abs() < 1e-15);
        assert!((m.angle_at(1_000 * MS + 120 * MS) - (0.5 + 0.5 * 40.0 * 0.01)).abs() < 1e-12);
        assert!((m.speed_at(1_000 * MS + 120 * MS) - 4.0).abs() < 1e-12);
    }

    #[test]
    fn limits_hold_under_random_commands_and_steps() {
        let limits = MotorLimits::default();
        let mut rng = SimRng::new(9);
        let mut m = Motor::new(limits, 0.0, 0);
        let mut t = 0u64;
        let mut prev = (0u64, m.speed());
        for _ in 0..2_000 {
            if rng.uniform() < 0.3 {
                m.command(t, rng.range(-25.0, 25.0));
            }
            let step = (rng.uniform() * 30.0 * MS as f64) as u64;
            let from = t;
            t += step;
            m.advance(t);
            // Sample inside the step: speed bounded, acceleration bounded, angle continuous
            // and consistent with the speed (mean-value bound).
            for k in 1..=10 {
                let ti = from + step * k / 10;
                let s = m.speed_at(ti);
                assert!(s.abs() <= limits.max_speed + 1e-12, "speed {s}");
                let dt = (ti - prev.0) as f64 * 1e-9;
                assert!(
                    (s - prev.1).abs() <= limits.max_accel * dt + 1e-9,
                    "accel {} over {dt}",
                    (s - prev.1) / dt
                );
                prev = (ti, s);
            }
        }
    }

    #[test]
    fn angle_at_is_exact_at_segment_ends_and_continuous() {
        let limits = MotorLimits::default();
        let mut m = Motor::new(limits, 0.0, 0);
        // +6 at 0 (effect 20 ms, reach 170 ms), -4 at 100 ms (effect 120 ms, while still
        // accelerating at speed 4: decelerate to -4, reached at 320 ms).
        m.command(0, 6.0);
        m.command(100 * MS, -4.0);
        m.advance(500 * MS);
        let a = |t: f64| -> f64 {
            // Analytic: 0 until 0.02; +40 until 0.12 (speed 4 at 0.12); -40 until 0.32
            // (speed -4); then -4.
            if t <= 0.02 {
                0.0
            } else if t <= 0.12 {
                20.0 * (t - 0.02).powi(2)
            } else if t <= 0.32 {
                let a0 = 20.0 * 0.01;
                let tau = t - 0.12;
                a0 + 4.0 * tau - 20.0 * tau * tau
            } else {
                let a1 = 0.2 + 4.0 * 0.2 - 20.0 * 0.04;
                a1 - 4.0 * (t - 0.32)
            }
        };
        for &t_ms in &[0u64, 20, 120, 320, 400, 500] {
            let got = m.angle_at(t_ms * MS);
            let want = a(t_ms as f64 * 1e-3);
            assert!((got - want).abs() < 1e-12, "t = {t_ms} ms: {got} vs {want}");
        }
        // Continuity around every segment end, to the nanosecond.
        for &t_ms in &[20u64, 120, 320] {
            let t = t_ms * MS;
            for d in 0..5 {
                let (x0, x1) = (m.angle_at(t - 1 + d), m.angle_at(t + d));
                assert!(
                    (x1 - x0).abs() < 10.0 * 1e-9 + 1e-13,
                    "jump at {t} ns: {x0} -> {x1}"
                );
            }
        }
        assert_eq!(m.angle(), m.angle_at(500 * MS));
    }

    #[test]
    fn many_small_advances_equal_one_large_one() {
        let limits = MotorLimits::default();
        let mut rng = SimRng::new(2);
        let commands: Vec<(u64, f64)> = (0..40)
            .map(|i| (i * 37 * MS, rng.range(-12.0, 12.0)))
            .collect();
        let mut coarse = Motor::new(limits, 1.0, 0);
        let mut fine = Motor::new(limits, 1.0, 0);
        let mut next = 0;
        let mut t = 0;
        while t < 1_600 * MS {
            // Commands go in as their time arrives; the coarse motor is told them at the
            // same instants but advances 100 ms at a time.
            while next < commands.len() && commands[next].0 <= t {
                fine.command(commands[next].0, commands[next].1);
                coarse.command(commands[next].0, commands[next].1);
                next += 1;
            }
            t += MS;
            fine.advance(t);
            if t % (100 * MS) == 0 {
                coarse.advance(t);
                for k in 0..100 {
                    let q = t - 100 * MS + k * MS;
                    assert!((coarse.angle_at(q) - fine.angle_at(q)).abs() < 1e-9);
                }
            }
        }
        assert!((coarse.angle() - fine.angle()).abs() < 1e-9);
        assert!((coarse.speed() - fine.speed()).abs() < 1e-9);
    }

    #[test]
    fn prediction_beyond_now_matches_advancing() {
        let mut m = Motor::new(MotorLimits::default(), 0.0, 0);
        m.command(0, 5.0);
        m.advance(10 * MS);
        m.command(10 * MS, -3.0);
        let predicted: Vec<f64> = (10..400).map(|k| m.angle_at(k * MS)).collect();
        let mut n = m.clone();
        n.advance(400 * MS);
        for (i, k) in (10..400).enumerate() {
            assert!((predicted[i] - n.angle_at(k * MS)).abs() < 1e-12, "{k} ms");
        }
        // Before the motor's start: its initial angle.
        let late = Motor::new(MotorLimits::default(), 2.0, 100 * MS);
        assert_eq!(late.angle_at(0), 2.0);
    }

    #[test]
    fn full_queue_replaces_the_oldest_pending_command() {
        let mut m = Motor::new(MotorLimits::default(), 0.0, 0);
        // 70 commands within the 20 ms delay: only the last 64 wait.
        for i in 0..70u64 {
            m.command(i * 1_000, if i < 6 { 9.0 } else { -1.0 });
        }
        assert_eq!(m.pending_commands(), COMMAND_QUEUE);
        m.advance(20 * MS + 5_000);
        // The +9 commands (the oldest) were dropped: the motor never turns positive.
        for k in 0..=100 {
            assert!(m.speed_at(k * 205_000) <= 0.0);
        }
        m.advance(100 * MS);
        assert_eq!(m.target(), -1.0);
        assert_eq!(m.pending_commands(), 0);
        // Going back is ignored; NaN is ignored; out-of-range commands clamp.
        m.advance(50 * MS);
        assert_eq!(m.time_ns(), 100 * MS);
        m.command(100 * MS, f64::NAN);
        m.command(100 * MS, 1e9);
        m.advance(2_000 * MS);
        assert_eq!(m.speed(), 10.0);
    }
}
