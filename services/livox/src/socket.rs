//! UDP sockets for the sensor's streams, with the receive buffer checked: the kernel caps
//! `SO_RCVBUF` at `net.core.rmem_max` without an error, and a small buffer drops
//! datagrams whenever the driver is a little late.

use std::net::{SocketAddrV4, UdpSocket};

use socket2::{Domain, Protocol, Socket, Type};

/// What the kernel granted for a socket's receive buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReceiveBuffer {
    pub asked: usize,
    /// Usable bytes: Linux reports twice what it counts for payload, and this is half that.
    pub granted: usize,
    /// `net.core.rmem_max`, when readable.
    pub kernel_max: Option<usize>,
}

impl ReceiveBuffer {
    pub fn is_short(&self) -> bool {
        self.granted < self.asked
    }
}

#[derive(Debug, thiserror::Error)]
#[error("UDP socket on {address}: {source}")]
pub struct SocketError {
    pub address: SocketAddrV4,
    #[source]
    pub source: std::io::Error,
}

/// A UDP socket bound to `address` with a receive buffer of `receive_buffer` bytes asked.
pub fn bind_udp(
    address: SocketAddrV4,
    receive_buffer: usize,
) -> Result<(UdpSocket, ReceiveBuffer), SocketError> {
    let wrap = |source| SocketError { address, source };
    let socket = Socket::new(Domain::IPV4, Type::DGRAM, Some(Protocol::UDP)).map_err(wrap)?;
    socket.set_recv_buffer_size(receive_buffer).map_err(wrap)?;
    socket.bind(&address.into()).map_err(wrap)?;
    let reported = socket.recv_buffer_size().map_err(wrap)?;
    let granted = if cfg!(target_os = "linux") {
        reported / 2
    } else {
        reported
    };
    let kernel_max = std::fs::read_to_string("/proc/sys/net/core/rmem_max")
        .ok()
        .and_then(|s| s.trim().parse().ok());
    Ok((
        socket.into(),
        ReceiveBuffer {
            asked: receive_buffer,
            granted,
            kernel_max,
        },
    ))
}
