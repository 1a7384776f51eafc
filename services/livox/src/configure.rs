//! The driver's side of the control protocol: send the settings, wait for the sensor's
//! acknowledgement, try again a few times.

use std::net::{SocketAddrV4, UdpSocket};
use std::time::{Duration, Instant};

use crate::command::{
    encode_settings, ControlFrame, HostAddress, Setting, SettingsAck, CMD_SET_PARAMETERS,
    CMD_TYPE_ACK, CMD_TYPE_COMMAND, SENDER_HOST,
};
use crate::config::LivoxConfig;

#[derive(Debug, thiserror::Error)]
pub enum ConfigureError {
    #[error("no acknowledgement from the sensor at {lidar} after {attempts} attempts of {timeout_ms} ms")]
    NoAnswer {
        lidar: SocketAddrV4,
        attempts: u32,
        timeout_ms: u64,
    },
    #[error(
        "the sensor at {lidar} refused the settings: ret_code {ret_code}, key {error_key:#06x}"
    )]
    Refused {
        lidar: SocketAddrV4,
        ret_code: u8,
        error_key: u16,
    },
    #[error("command socket to {lidar}: {source}")]
    Io {
        lidar: SocketAddrV4,
        #[source]
        source: std::io::Error,
    },
}

/// The settings `config` asks of the sensor.
pub fn settings_of(config: &LivoxConfig) -> [Setting; 5] {
    let host = |host_port, lidar_port| HostAddress {
        host_ip: config.host_ip,
        host_port,
        lidar_port,
    };
    [
        Setting::PointDataType(config.data_type),
        Setting::PointDataHost(host(config.point_data_port, config.lidar_point_data_port)),
        Setting::ImuDataHost(host(config.imu_data_port, config.lidar_imu_data_port)),
        Setting::ImuEnabled(true),
        Setting::WorkModeNormal,
    ]
}

/// Sends `settings` to the sensor at `lidar` from `socket` and waits for its
/// acknowledgement (`timeout` per attempt).
pub fn configure(
    socket: &UdpSocket,
    lidar: SocketAddrV4,
    settings: &[Setting],
    timeout: Duration,
    attempts: u32,
) -> Result<(), ConfigureError> {
    let io = |source| ConfigureError::Io { lidar, source };
    let mut data = Vec::with_capacity(64);
    encode_settings(settings, &mut data);
    let mut frame = Vec::with_capacity(96);
    let mut reply = [0u8; 256];
    for attempt in 0..attempts {
        ControlFrame {
            seq_num: attempt,
            cmd_id: CMD_SET_PARAMETERS,
            cmd_type: CMD_TYPE_COMMAND,
            sender_type: SENDER_HOST,
            data: &data,
        }
        .encode(&mut frame);
        socket.send_to(&frame, lidar).map_err(io)?;
        let deadline = Instant::now() + timeout;
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            socket
                .set_read_timeout(Some(left.max(Duration::from_millis(1))))
                .map_err(io)?;
            let len = match socket.recv_from(&mut reply) {
                Ok((len, from)) if from == std::net::SocketAddr::V4(lidar) => len,
                Ok(_) => continue,
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) =>
                {
                    break
                }
                Err(e) => return Err(io(e)),
            };
            let Ok(answer) = ControlFrame::parse(&reply[..len]) else {
                tracing::warn!("livox: malformed answer from {lidar} ignored");
                continue;
            };
            if answer.cmd_type != CMD_TYPE_ACK
                || answer.cmd_id != CMD_SET_PARAMETERS
                || answer.seq_num != attempt
            {
                continue;
            }
            let ack = SettingsAck::parse(answer.data).map_err(|_| ConfigureError::Refused {
                lidar,
                ret_code: 0xFF,
                error_key: 0,
            })?;
            if ack.ret_code != 0 {
                return Err(ConfigureError::Refused {
                    lidar,
                    ret_code: ack.ret_code,
                    error_key: ack.error_key,
                });
            }
            return Ok(());
        }
        tracing::warn!(
            "livox: no answer from {lidar} within {} ms (attempt {} of {attempts})",
            timeout.as_millis(),
            attempt + 1
        );
    }
    Err(ConfigureError::NoAnswer {
        lidar,
        attempts,
        timeout_ms: timeout.as_millis() as u64,
    })
}
