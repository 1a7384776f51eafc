/// Why a bus operation failed. Every variant names the topic (or file) involved.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    #[error("domain name {domain:?} is not usable as a shared-memory prefix: {reason}")]
    InvalidDomain { domain: String, reason: String },
    #[error("this user's bus space: {reason}")]
    UserSpace { reason: String },
    #[error("{}: belongs to uid {owner}, not to this user: another user made a file of this domain's name; remove it (as root) or use another domain", path.display())]
    ForeignFile {
        path: std::path::PathBuf,
        owner: u32,
    },
    #[error("iceoryx2 config file {path}: {reason}")]
    Config { path: String, reason: String },
    #[error("cannot create the iceoryx2 node {name:?}: {reason}")]
    Node { name: String, reason: String },
    #[error("topic {topic}: cannot open the service: {reason}")]
    Service { topic: String, reason: String },
    #[error("topic {topic}: cannot create a {port}: {reason}")]
    Port {
        topic: String,
        port: &'static str,
        reason: String,
    },
    #[error("topic {topic}: cannot loan a sample: {reason}")]
    Loan { topic: String, reason: String },
    #[error("topic {topic}: cannot send: {reason}")]
    Send { topic: String, reason: String },
    #[error("topic {topic}: cannot receive: {reason}")]
    Receive { topic: String, reason: String },
    #[error("topic {topic}: expected {expected} bytes of {type_name}, got {got}")]
    WrongSize {
        topic: String,
        type_name: &'static str,
        expected: usize,
        got: usize,
    },
    #[error("unknown topic {topic:?} (known: {known})")]
    UnknownTopic { topic: String, known: String },
    #[error("waiting for events failed: {reason}")]
    Wait { reason: String },
    #[error(
        "the {transport} transport is not in this build: build with \
         `cargo build --release --features copy-transport`"
    )]
    TransportNotBuilt { transport: &'static str },
    #[cfg(feature = "copy-transport")]
    #[error("topic {topic}: cannot {op} the socket {}: {error}", path.display())]
    Socket {
        topic: String,
        path: std::path::PathBuf,
        op: &'static str,
        error: std::io::Error,
    },
    #[cfg(feature = "copy-transport")]
    #[error(
        "topic {topic}: a live publisher already listens on {} (the copy transport takes one publisher per topic)",
        path.display()
    )]
    TopicTaken {
        topic: String,
        path: std::path::PathBuf,
    },
}

pub(crate) fn reason(e: impl core::fmt::Debug) -> String {
    format!("{e:?}")
}
