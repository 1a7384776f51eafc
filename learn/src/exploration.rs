//! Exploration noise correlated in time: a_t = mu_t + e_t with the AR(1) process
//!
//! ```text
//! e_t = phi e_{t-1} + sqrt(1 - phi^2) sigma xi_t,   xi_t ~ N(0, 1),   e_0 = 0
//! ```
//!
//! so that e's stationary sd is sigma and its correlation time is -dt / ln(phi). White
//! noise (phi = 0) changes the rotor speed by sigma every 0.1 s period, a random walk of
//! the rotor angle that averages out within a second; correlated noise holds a deviation of
//! the speed for about its correlation time, and so turns the rotor to other angles long
//! enough to change what the LiDAR sees.
//!
//! Given the past, a_t ~ N(mu_t + phi e_{t-1}, (1 - phi^2) sigma^2): the policy's density is
//! that of the innovation, with e_{t-1} part of the stored sample (it is the noise already
//! drawn, whatever the weights).

#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum ExplorationError {
    #[error("exploration correlation time {0} s must be finite and >= 0 (0: white noise)")]
    BadTime(f64),
    #[error("control period {0} s must be positive")]
    BadPeriod(f64),
}

/// phi = exp(-period / time), 0 for white noise (`time` 0).
pub fn correlation_of(time_s: f64, period_s: f64) -> Result<f64, ExplorationError> {
    if !(time_s.is_finite() && time_s >= 0.0) {
        return Err(ExplorationError::BadTime(time_s));
    }
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(ExplorationError::BadPeriod(period_s));
    }
    Ok(if time_s == 0.0 {
        0.0
    } else {
        (-period_s / time_s).exp()
    })
}

/// One episode's noise state e_{t-1}.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CorrelatedNoise {
    correlation: f64,
    previous: f64,
}

impl CorrelatedNoise {
    /// `correlation` phi in [0, 1) (see [`correlation_of`]).
    pub fn new(correlation: f64) -> Self {
        debug_assert!((0.0..1.0).contains(&correlation));
        Self {
            correlation,
            previous: 0.0,
        }
    }

    /// A new episode: e_0 = 0.
    pub fn reset(&mut self) {
        self.previous = 0.0;
    }

    /// phi e_{t-1}: the shift of this step's conditional mean.
    pub fn offset(&self) -> f64 {
        if self.correlation == 0.0 {
            0.0
        } else {
            self.correlation * self.previous
        }
    }

    /// e_t from the innovation's sd sqrt(1 - phi^2) sigma and a standard normal draw.
    pub fn advance(&mut self, innovation_sigma: f64, standard_normal: f64) -> f64 {
        let e = self.offset() + innovation_sigma * standard_normal;
        self.previous = e;
        e
    }
}

/// sqrt(1 - phi^2): the innovation's sd over the stationary sd.
pub fn innovation_scale(correlation: f64) -> f64 {
    if correlation == 0.0 {
        1.0
    } else {
        (1.0 - correlation * correlation).sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeos_controller::SplitMix64;

    #[test]
    fn has_the_stated_sd_and_correlation() {
        let (sigma, time_s, period_s) = (1.5, 1.0, 0.1);
        let phi = correlation_of(time_s, period_s).expect("valid");
        let mut noise = CorrelatedNoise::new(phi);
        let mut rng = SplitMix64::new(3);
        let innovation = innovation_scale(phi) * sigma;
        // Past the start-up (e_0 = 0), so that the samples are stationary.
        for _ in 0..200 {
            noise.advance(innovation, rng.normal());
        }
        let samples: Vec<f64> = (0..400_000)
            .map(|_| noise.advance(innovation, rng.normal()))
            .collect();
        let n = samples.len() as f64;
        let variance = samples.iter().map(|e| e * e).sum::<f64>() / n;
        let lag = |k: usize| {
            samples
                .iter()
                .zip(&samples[k..])
                .map(|(a, b)| a * b)
                .sum::<f64>()
                / (n - k as f64)
                / variance
        };
        assert!(
            (variance.sqrt() - sigma).abs() < 0.03 * sigma,
            "sd {}",
            variance.sqrt()
        );
        assert!((lag(1) - phi).abs() < 0.01, "lag-1 correlation {}", lag(1));
        // One correlation time apart: e^-1.
        assert!(
            (lag(10) - (-1.0f64).exp()).abs() < 0.02,
            "correlation after 1 s {}",
            lag(10)
        );
    }

    #[test]
    fn white_noise_is_the_draw_itself() {
        let mut noise = CorrelatedNoise::new(correlation_of(0.0, 0.1).expect("valid"));
        let mut rng = SplitMix64::new(5);
        for _ in 0..100 {
            let xi = rng.normal();
            assert_eq!(noise.offset(), 0.0);
            assert_eq!(noise.advance(0.7, xi).to_bits(), (0.7 * xi).to_bits());
        }
        assert_eq!(innovation_scale(0.0), 1.0);
    }

    #[test]
    fn refuses_bad_times() {
        assert!(matches!(
            correlation_of(-1.0, 0.1),
            Err(ExplorationError::BadTime(_))
        ));
        assert!(correlation_of(f64::NAN, 0.1).is_err());
        assert!(correlation_of(f64::INFINITY, 0.1).is_err());
        assert!(matches!(
            correlation_of(1.0, 0.0),
            Err(ExplorationError::BadPeriod(_))
        ));
    }
}
