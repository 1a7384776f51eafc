//! The policies the controller can run: the paper's baselines and AEOS.

use aeos_types::PolicyId;
use serde::Deserialize;
use std::fmt;
use std::str::FromStr;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize)]
#[serde(try_from = "String")]
pub enum Policy {
    /// Constant `slow_speed` (1 rad/s).
    FixedSlow,
    /// Constant `fast_speed` (8 rad/s).
    FixedFast,
    /// A new speed uniform in [-omega_max, omega_max] every step, from a seeded generator.
    Random,
    /// MPC on C_unc alone.
    Mpc,
    /// MPC on C_nn alone (AEOS without C_unc).
    NnOnly,
    /// MPC on C_unc + C_nn.
    Aeos,
}

impl Policy {
    pub const ALL: [Policy; 6] = [
        Policy::FixedSlow,
        Policy::FixedFast,
        Policy::Random,
        Policy::Mpc,
        Policy::NnOnly,
        Policy::Aeos,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Policy::FixedSlow => "fixed-slow",
            Policy::FixedFast => "fixed-fast",
            Policy::Random => "random",
            Policy::Mpc => "mpc",
            Policy::NnOnly => "nn-only",
            Policy::Aeos => "aeos",
        }
    }

    pub fn id(self) -> PolicyId {
        match self {
            Policy::FixedSlow => PolicyId::FixedSlow,
            Policy::FixedFast => PolicyId::FixedFast,
            Policy::Random => PolicyId::Random,
            Policy::Mpc => PolicyId::Mpc,
            Policy::NnOnly => PolicyId::NnOnly,
            Policy::Aeos => PolicyId::Aeos,
        }
    }

    /// Whether it needs an uncertainty profile.
    pub fn uses_uncertainty(self) -> bool {
        matches!(self, Policy::Mpc | Policy::Aeos)
    }

    /// Whether it needs a panorama for the network.
    pub fn uses_network(self) -> bool {
        matches!(self, Policy::NnOnly | Policy::Aeos)
    }

    pub fn uses_solver(self) -> bool {
        self.uses_uncertainty() || self.uses_network()
    }
}

impl fmt::Display for Policy {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error(
    "unknown policy {name:?}; valid policies: fixed-slow, fixed-fast, random, mpc, nn-only, aeos"
)]
pub struct UnknownPolicy {
    pub name: String,
}

impl FromStr for Policy {
    type Err = UnknownPolicy;

    fn from_str(name: &str) -> Result<Self, Self::Err> {
        Policy::ALL
            .into_iter()
            .find(|p| p.name() == name)
            .ok_or_else(|| UnknownPolicy {
                name: name.to_owned(),
            })
    }
}

impl TryFrom<String> for Policy {
    type Error = UnknownPolicy;

    fn try_from(name: String) -> Result<Self, Self::Error> {
        name.parse()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_unknown_names_list_the_valid_ones() {
        for p in Policy::ALL {
            assert_eq!(p.name().parse::<Policy>(), Ok(p));
        }
        let err = "fast".parse::<Policy>().unwrap_err().to_string();
        for p in Policy::ALL {
            assert!(err.contains(p.name()), "{err}");
        }
        assert!(err.contains("\"fast\""));
    }
}
