//! The Livox Mid-360 Ethernet protocol, as the vendor documents it ("Livox LiDAR
//! Communication Protocol – Mid360") and the open-source Livox-SDK2 defines it
//! (`include/livox_lidar_def.h`, `sdk_core/comm/sdk_protocol.*`).
//!
//! - [`header`]: the 36-byte header of point-cloud and IMU datagrams;
//! - [`points`] and [`imu`]: their payloads (Cartesian 32-bit mm and 16-bit cm points with
//!   reflectivity and tag; IMU samples in g and rad/s);
//! - [`command`]: the control protocol (work mode, host addresses and ports, data type)
//!   with its CRC-16 and CRC-32;
//! - [`decoder`]: datagrams to `sensor/lidar` packets and `sensor/imu` samples, with every
//!   bad packet counted by kind ([`faults`]) and lost packets found from the UDP counter;
//! - [`packetizer`]: the other direction, simulated scans and IMU as Mid-360 datagrams, and
//!   [`emulator`], the sensor's side of the control protocol, for testing without hardware;
//! - [`socket`]: UDP sockets with a receive buffer that is checked against the kernel's
//!   limit.
//!
//! Nothing here touches the bus: the `aeos service livox` shell does.

#![warn(clippy::unwrap_used, clippy::expect_used, clippy::print_stdout)]

pub mod command;
pub mod config;
pub mod configure;
pub mod crc;
pub mod decoder;
pub mod emulator;
pub mod faults;
pub mod header;
pub mod imu;
pub mod packetizer;
pub mod points;
pub mod socket;

pub use config::LivoxConfig;
pub use decoder::{Decoded, Mid360Decoder};
pub use faults::{FaultCounters, PacketFault};
pub use header::{DataType, PacketHeader, TimestampType, HEADER_LEN};
pub use packetizer::Mid360Packetizer;
