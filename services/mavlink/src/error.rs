//! The crate's one error type.

/// What can go wrong between the bus and the autopilot.
#[derive(Debug, thiserror::Error)]
pub enum MavlinkError {
    /// A configuration field is out of range; `field` names it as in the TOML.
    #[error("mavlink config: {field}: {reason}")]
    Config { field: &'static str, reason: String },
    /// The MAVLink connection string could not be opened.
    #[error("mavlink: cannot open {address:?}: {source}")]
    Connect {
        address: String,
        #[source]
        source: std::io::Error,
    },
    /// Writing a message to the link failed.
    #[error("mavlink: cannot send {message} to {address:?}: {reason}")]
    Send {
        message: &'static str,
        address: String,
        reason: String,
    },
    /// The receive thread could not be started.
    #[error("mavlink: cannot start the receive thread: {0}")]
    Thread(#[source] std::io::Error),
    /// The bus (subscriber, waiter, status) failed.
    #[error(transparent)]
    Bus(#[from] aeos_bus::BusError),
}
