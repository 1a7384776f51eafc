//! Rotor policies that need no perception: the paper's fixed-rate and random baselines.

use crate::SimRng;

/// A rotor speed policy that ignores the scene.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum OpenLoopPolicy {
    /// 1 rad/s.
    FixedSlow,
    /// 8 rad/s.
    FixedFast,
    /// A new speed drawn uniformly in [-max, max] every scan.
    Random { max_speed: f64 },
    /// 0 rad/s: the rotor held still, a LiDAR fixed to the body (as on most drones).
    Still,
}

impl OpenLoopPolicy {
    pub fn from_name(name: &str, max_speed: f64) -> Option<Self> {
        match name {
            "fixed-slow" => Some(Self::FixedSlow),
            "fixed-fast" => Some(Self::FixedFast),
            "random" => Some(Self::Random { max_speed }),
            "still" => Some(Self::Still),
            _ => None,
        }
    }

    pub fn name(&self) -> &'static str {
        match self {
            Self::FixedSlow => "fixed-slow",
            Self::FixedFast => "fixed-fast",
            Self::Random { .. } => "random",
            Self::Still => "still",
        }
    }

    /// The command for the next scan.
    pub fn command(&self, rng: &mut SimRng) -> f64 {
        match *self {
            Self::FixedSlow => 1.0,
            Self::FixedFast => 8.0,
            Self::Random { max_speed } => rng.range(-max_speed, max_speed),
            Self::Still => 0.0,
        }
    }
}
