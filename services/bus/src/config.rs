use std::path::PathBuf;
use std::time::Duration;

/// What a publisher does when a subscriber's buffer is full.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Delivery {
    /// Drop the sample for that subscriber at once and count it (onboard default: a stage
    /// never waits for a slow consumer).
    Realtime,
    /// Wait until the subscriber has room, up to `BusConfig::max_block`, then drop and count
    /// (replay at full speed, offline runs, tests: nothing is lost unless a peer is dead).
    Lossless,
}

/// How messages of the data topics move between processes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Transport {
    /// iceoryx2 shared memory: the subscriber reads the publisher's sample in place.
    #[default]
    ZeroCopy,
    /// Each message copied through a Unix domain socket per topic (the publisher listens,
    /// subscribers connect), to measure what zero-copy saves. The iceoryx2 node itself, and
    /// with it `aeos/status`, dead-node cleanup and `aeos up`'s checks, stays as it is.
    /// Only in builds with the `copy-transport` feature ([`Transport::is_built`]); it can
    /// always be named, so that a build without it refuses it by name.
    Copy,
}

impl Transport {
    /// Whether this build has the transport: [`Transport::Copy`] only with the
    /// `copy-transport` feature.
    pub const fn is_built(self) -> bool {
        match self {
            Transport::ZeroCopy => true,
            Transport::Copy => cfg!(feature = "copy-transport"),
        }
    }

    /// The name used by `AEOS_TRANSPORT` and the command line.
    pub fn as_str(self) -> &'static str {
        match self {
            Transport::ZeroCopy => "zero-copy",
            Transport::Copy => "copy",
        }
    }

    /// The transport of a name, `zero-copy` or `copy`.
    pub fn parse(name: &str) -> Option<Self> {
        match name {
            "zero-copy" => Some(Transport::ZeroCopy),
            "copy" => Some(Transport::Copy),
            _ => None,
        }
    }
}

/// Where and how a process joins the bus.
#[derive(Debug, Clone, PartialEq)]
pub struct BusConfig {
    /// Processes share topics only within one domain; it prefixes every shared-memory file.
    pub domain: String,
    pub delivery: Delivery,
    /// Longest wait for a full subscriber in [`Delivery::Lossless`]; a peer that takes longer
    /// is treated as dead for that sample.
    pub max_block: Duration,
    pub transport: Transport,
    /// iceoryx2's own configuration file, if any.
    pub iceoryx2_config: Option<PathBuf>,
}

/// Environment variables read by [`BusConfig::from_env`].
pub const ENV_DOMAIN: &str = "AEOS_DOMAIN";
pub const ENV_DELIVERY: &str = "AEOS_DELIVERY";
pub const ENV_TRANSPORT: &str = "AEOS_TRANSPORT";
pub const ENV_ICEORYX2_CONFIG: &str = "AEOS_ICEORYX2_CONFIG";

impl Default for BusConfig {
    fn default() -> Self {
        Self {
            domain: "aeos".to_string(),
            delivery: Delivery::Realtime,
            max_block: Duration::from_secs(2),
            transport: Transport::ZeroCopy,
            iceoryx2_config: None,
        }
    }
}

impl BusConfig {
    /// Defaults, overridden by `AEOS_DOMAIN`, `AEOS_DELIVERY` (`realtime` | `lossless`),
    /// `AEOS_TRANSPORT` (`zero-copy` | `copy`) and `AEOS_ICEORYX2_CONFIG`; without the last, `config/iceoryx2.toml` in the working
    /// directory is used when it exists.
    pub fn from_env() -> Self {
        let mut config = Self::default();
        if let Ok(domain) = std::env::var(ENV_DOMAIN) {
            if !domain.is_empty() {
                config.domain = domain;
            }
        }
        if let Ok(delivery) = std::env::var(ENV_DELIVERY) {
            match delivery.as_str() {
                "lossless" => config.delivery = Delivery::Lossless,
                "realtime" => config.delivery = Delivery::Realtime,
                other => tracing::warn!(
                    "{ENV_DELIVERY}={other:?} is neither 'realtime' nor 'lossless'; using realtime"
                ),
            }
        }
        if let Ok(transport) = std::env::var(ENV_TRANSPORT) {
            match Transport::parse(&transport) {
                Some(t) => config.transport = t,
                None => tracing::warn!(
                    "{ENV_TRANSPORT}={transport:?} is neither 'zero-copy' nor 'copy'; using zero-copy"
                ),
            }
        }
        config.iceoryx2_config = match std::env::var_os(ENV_ICEORYX2_CONFIG) {
            Some(path) => Some(PathBuf::from(path)),
            None => {
                let local = PathBuf::from("config/iceoryx2.toml");
                local.exists().then_some(local)
            }
        };
        config
    }

    /// The variables that make a child process join the same bus the same way.
    pub fn to_env(&self) -> Vec<(&'static str, String)> {
        let mut env = vec![
            (ENV_DOMAIN, self.domain.clone()),
            (
                ENV_DELIVERY,
                match self.delivery {
                    Delivery::Realtime => "realtime".to_string(),
                    Delivery::Lossless => "lossless".to_string(),
                },
            ),
            (ENV_TRANSPORT, self.transport.as_str().to_string()),
        ];
        if let Some(path) = &self.iceoryx2_config {
            env.push((ENV_ICEORYX2_CONFIG, path.display().to_string()));
        }
        env
    }

    /// The shared-memory file prefix of this domain, which carries this user's key
    /// ([`crate::user_space`]).
    pub fn prefix(&self) -> Result<String, crate::BusError> {
        Ok(crate::user_space::user_space()?.prefix(&self.domain))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn transport_names_round_trip_and_go_to_children() {
        for t in [Transport::ZeroCopy, Transport::Copy] {
            assert_eq!(Transport::parse(t.as_str()), Some(t));
        }
        assert_eq!(Transport::parse("shm"), None);
        let config = BusConfig {
            transport: Transport::Copy,
            ..BusConfig::default()
        };
        assert!(config
            .to_env()
            .contains(&(ENV_TRANSPORT, "copy".to_string())));
        assert_eq!(BusConfig::default().transport, Transport::ZeroCopy);
    }
}
