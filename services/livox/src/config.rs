//! `[livox]` of the onboard configuration. The ports are the Mid-360's defaults (Livox-SDK2
//! `samples/*/mid360_config.json`).

use std::net::Ipv4Addr;

use serde::{Deserialize, Serialize};

use crate::header::DataType;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LivoxConfig {
    /// The sensor's address. Set, the driver configures it at start (data type, host
    /// addresses, IMU on, work mode normal); unset (the default), it only listens.
    pub lidar_ip: Option<Ipv4Addr>,
    /// The address the sensor is told to send to (default 192.168.1.5, Livox's sample).
    pub host_ip: Ipv4Addr,
    /// The local address the driver binds (default 0.0.0.0: every interface).
    pub bind_ip: Ipv4Addr,
    /// Host ports for point-cloud data, IMU data and commands (default 56301, 56401, 56101).
    pub point_data_port: u16,
    pub imu_data_port: u16,
    pub command_port: u16,
    /// The sensor's ports (default 56100 commands, 56300 points, 56400 IMU).
    pub lidar_command_port: u16,
    pub lidar_point_data_port: u16,
    pub lidar_imu_data_port: u16,
    /// Points as 32-bit millimetres (`cartesian-high`, default) or 16-bit centimetres
    /// (`cartesian-low`); sent to the sensor when `lidar_ip` is set.
    pub data_type: DataType,
    /// Skip datagrams whose CRC-32 disagrees (default true).
    pub check_crc: bool,
    /// Receive buffer asked of the kernel per socket, bytes (default 4 MiB: 1.4 s of
    /// points at 200,000 points/s); 65536-268435456. The kernel caps it at
    /// `net.core.rmem_max`, and the driver says so.
    pub receive_buffer_bytes: usize,
    /// How long to wait for the sensor's acknowledgement, ms (default 500); 1-60000.
    pub command_timeout_ms: u64,
    /// Tries of the configuration command (default 3); 1-100.
    pub command_attempts: u32,
    /// `sensor_id` of the published packets (default 0).
    pub sensor_id: u32,
}

impl Default for LivoxConfig {
    fn default() -> Self {
        Self {
            lidar_ip: None,
            host_ip: Ipv4Addr::new(192, 168, 1, 5),
            bind_ip: Ipv4Addr::UNSPECIFIED,
            point_data_port: 56301,
            imu_data_port: 56401,
            command_port: 56101,
            lidar_command_port: 56100,
            lidar_point_data_port: 56300,
            lidar_imu_data_port: 56400,
            data_type: DataType::CartesianHigh,
            check_crc: true,
            receive_buffer_bytes: 4 << 20,
            command_timeout_ms: 500,
            command_attempts: 3,
            sensor_id: 0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("livox.{field} = {value}: {rule}")]
pub struct LivoxConfigError {
    pub field: &'static str,
    pub value: String,
    pub rule: &'static str,
}

impl LivoxConfig {
    pub fn validate(&self) -> Result<(), LivoxConfigError> {
        let fail = |field, value: &dyn std::fmt::Display, rule| {
            Err(LivoxConfigError {
                field,
                value: value.to_string(),
                rule,
            })
        };
        let ports = [
            ("point_data_port", self.point_data_port),
            ("imu_data_port", self.imu_data_port),
            ("command_port", self.command_port),
            ("lidar_command_port", self.lidar_command_port),
            ("lidar_point_data_port", self.lidar_point_data_port),
            ("lidar_imu_data_port", self.lidar_imu_data_port),
        ];
        for (field, port) in ports {
            if port == 0 {
                return fail(field, &port, "must be a port, 1-65535");
            }
        }
        let host = [self.point_data_port, self.imu_data_port, self.command_port];
        if host[0] == host[1] || host[0] == host[2] || host[1] == host[2] {
            return fail(
                "point_data_port",
                &self.point_data_port,
                "the three host ports must differ",
            );
        }
        if self.data_type == DataType::Imu {
            return fail(
                "data_type",
                &"imu",
                "must be cartesian-high or cartesian-low",
            );
        }
        if !(65_536..=268_435_456).contains(&self.receive_buffer_bytes) {
            return fail(
                "receive_buffer_bytes",
                &self.receive_buffer_bytes,
                "must be 65536-268435456",
            );
        }
        if !(1..=60_000).contains(&self.command_timeout_ms) {
            return fail(
                "command_timeout_ms",
                &self.command_timeout_ms,
                "must be 1-60000",
            );
        }
        if !(1..=100).contains(&self.command_attempts) {
            return fail("command_attempts", &self.command_attempts, "must be 1-100");
        }
        Ok(())
    }
}
