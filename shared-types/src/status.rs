use bytemuck::{Pod, Zeroable};
use iceoryx2::prelude::ZeroCopySend;

use crate::{Trace, SERVICE_NAME_LEN};

/// A service's name as fixed bytes, NUL padded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct ServiceName32 {
    pub bytes: [u8; SERVICE_NAME_LEN],
}

impl ServiceName32 {
    /// The name, cut at `SERVICE_NAME_LEN` bytes on a character boundary.
    pub fn new(name: &str) -> Self {
        let mut bytes = [0u8; SERVICE_NAME_LEN];
        let mut end = name.len().min(SERVICE_NAME_LEN);
        while !name.is_char_boundary(end) {
            end -= 1;
        }
        bytes[..end].copy_from_slice(&name.as_bytes()[..end]);
        Self { bytes }
    }

    pub fn as_str(&self) -> &str {
        let end = self
            .bytes
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(SERVICE_NAME_LEN);
        std::str::from_utf8(&self.bytes[..end]).unwrap_or("<invalid>")
    }
}

/// A service's health, published about once a second (`aeos/status`).
#[derive(Debug, Clone, Copy, PartialEq, Pod, Zeroable, ZeroCopySend)]
#[repr(C)]
pub struct ServiceStatus {
    pub trace: Trace,
    pub name: ServiceName32,
    pub pid: u32,
    pub _reserved: u32,
    /// Messages received from all subscriptions.
    pub messages_in: u64,
    /// Messages published.
    pub messages_out: u64,
    /// Messages a subscriber of ours could not take (full buffer) or we discarded.
    pub drops: u64,
    /// Messages missing in the sequence numbers we received.
    pub sequence_gaps: u64,
    /// Bad inputs rejected (NaN, out of order, corrupt).
    pub input_errors: u64,
}
