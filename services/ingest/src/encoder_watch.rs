//! How far a process may take LiDAR packets ahead of the encoder: up to one scan period
//! past the newest encoder sample, so that the samples covering a scan are in before it is
//! assembled, however the topics interleave on arrival. An encoder that has been silent for
//! [`ENCODER_SILENCE`] of wall time no longer holds packets or scans back.

use std::time::Duration;

/// With no encoder sample for this long, packets are taken without waiting for it and
/// waiting scans go out with held rotor angles.
pub const ENCODER_SILENCE: Duration = Duration::from_millis(500);

#[derive(Debug, Clone, Copy)]
pub struct EncoderWatch {
    /// Sensor time of the newest encoder sample taken.
    newest_ns: Option<u64>,
    /// Wall time at which encoder samples were last taken (or the watch started).
    heard_wall_ns: u64,
}

impl EncoderWatch {
    /// Silence counts from `now_wall_ns`.
    pub fn new(now_wall_ns: u64) -> Self {
        Self {
            newest_ns: None,
            heard_wall_ns: now_wall_ns,
        }
    }

    /// An encoder sample at sensor time `time_ns` was taken.
    pub fn sample(&mut self, time_ns: u64) {
        self.newest_ns = Some(time_ns);
    }

    /// Encoder samples arrived at wall time `now_wall_ns`.
    pub fn heard(&mut self, now_wall_ns: u64) {
        self.heard_wall_ns = now_wall_ns;
    }

    pub fn silent(&self, now_wall_ns: u64) -> bool {
        now_wall_ns.saturating_sub(self.heard_wall_ns) > ENCODER_SILENCE.as_nanos() as u64
    }

    /// The latest packet time that may be taken before the encoder is looked at again
    /// (`u64::MAX`: no limit, the encoder is silent or has never been heard).
    pub fn packet_limit_ns(&self, now_wall_ns: u64, scan_period_ns: u64) -> u64 {
        match self.newest_ns {
            Some(newest) if !self.silent(now_wall_ns) => newest + scan_period_ns,
            _ => u64::MAX,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;
    const PERIOD: u64 = 100 * MS;

    #[test]
    fn packets_wait_for_an_encoder_once_heard_until_it_falls_silent() {
        let mut watch = EncoderWatch::new(0);
        assert_eq!(watch.packet_limit_ns(0, PERIOD), u64::MAX, "never heard");
        watch.sample(7 * MS);
        watch.heard(10 * MS);
        assert_eq!(watch.packet_limit_ns(10 * MS, PERIOD), 7 * MS + PERIOD);
        let silence = ENCODER_SILENCE.as_nanos() as u64;
        assert!(!watch.silent(10 * MS + silence));
        assert!(watch.silent(10 * MS + silence + 1));
        assert_eq!(
            watch.packet_limit_ns(10 * MS + silence + 1, PERIOD),
            u64::MAX
        );
    }

    #[test]
    fn silence_counts_from_the_start_before_any_sample() {
        let watch = EncoderWatch::new(5 * MS);
        let silence = ENCODER_SILENCE.as_nanos() as u64;
        assert!(!watch.silent(5 * MS + silence));
        assert!(watch.silent(5 * MS + silence + 1));
    }
}
