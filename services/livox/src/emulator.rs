//! The sensor's side of the link, for running the real driver without a Mid-360: it sends
//! datagrams from the sensor's ports to the host's, and answers the parameter-configuration
//! command as the sensor does (data type, host addresses, IMU on/off, work mode).

use std::net::{Ipv4Addr, SocketAddrV4, UdpSocket};

use aeos_types::{LidarPacket, RawImu};

use crate::command::{
    parse_settings, ControlFrame, Setting, SettingsAck, CMD_SET_PARAMETERS, CMD_TYPE_ACK,
    CMD_TYPE_COMMAND, SENDER_LIDAR,
};
use crate::config::LivoxConfig;
use crate::header::TimestampType;
use crate::packetizer::Mid360Packetizer;

/// `ret_code` for a key the sensor refuses.
const RET_UNSUPPORTED_KEY: u8 = 0x01;

pub struct Mid360Emulator {
    packetizer: Mid360Packetizer,
    points: UdpSocket,
    imu: UdpSocket,
    commands: UdpSocket,
    point_host: SocketAddrV4,
    imu_host: SocketAddrV4,
    imu_enabled: bool,
    buffer: Vec<u8>,
    reply: Vec<u8>,
    commands_answered: u64,
}

impl Mid360Emulator {
    /// Binds the sensor's three ports on `lidar_ip` and sends to `config`'s host address
    /// and ports until a command says otherwise. Timestamps are `timestamp_type` (the
    /// simulator's clock stands for a PTP master).
    pub fn bind(
        lidar_ip: Ipv4Addr,
        config: &LivoxConfig,
        timestamp_type: TimestampType,
    ) -> std::io::Result<Self> {
        let bind = |port| UdpSocket::bind(SocketAddrV4::new(lidar_ip, port));
        let commands = bind(config.lidar_command_port)?;
        commands.set_nonblocking(true)?;
        Ok(Self {
            packetizer: Mid360Packetizer::new(config.data_type, timestamp_type),
            points: bind(config.lidar_point_data_port)?,
            imu: bind(config.lidar_imu_data_port)?,
            commands,
            point_host: SocketAddrV4::new(config.host_ip, config.point_data_port),
            imu_host: SocketAddrV4::new(config.host_ip, config.imu_data_port),
            imu_enabled: true,
            buffer: vec![0; 2048],
            reply: Vec::with_capacity(64),
            commands_answered: 0,
        })
    }

    pub fn send_points(&mut self, packet: &LidarPacket) -> std::io::Result<()> {
        let (socket, to) = (&self.points, self.point_host);
        self.packetizer
            .points(packet, |datagram| socket.send_to(datagram, to).map(|_| ()))
    }

    pub fn send_imu(&mut self, sample: &RawImu) -> std::io::Result<()> {
        if !self.imu_enabled {
            return Ok(());
        }
        let (socket, to) = (&self.imu, self.imu_host);
        self.packetizer
            .imu(sample, |datagram| socket.send_to(datagram, to).map(|_| ()))
    }

    pub fn commands_answered(&self) -> u64 {
        self.commands_answered
    }

    /// Answers every command waiting on the command port; returns how many.
    pub fn serve_commands(&mut self) -> std::io::Result<usize> {
        let mut served = 0;
        loop {
            let (len, from) = match self.commands.recv_from(&mut self.buffer) {
                Ok(got) => got,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => return Ok(served),
                Err(e) => return Err(e),
            };
            let Ok(frame) = ControlFrame::parse(&self.buffer[..len]) else {
                tracing::warn!("livox emulator: malformed control frame from {from} ignored");
                continue;
            };
            if frame.cmd_type != CMD_TYPE_COMMAND || frame.cmd_id != CMD_SET_PARAMETERS {
                continue;
            }
            let seq_num = frame.seq_num;
            let settings = parse_settings(frame.data);
            let ack = match settings {
                Ok(settings) => self.apply(&settings),
                Err(_) => SettingsAck {
                    ret_code: RET_UNSUPPORTED_KEY,
                    error_key: 0xFFFF,
                },
            };
            let data = ack.encode();
            ControlFrame {
                seq_num,
                cmd_id: CMD_SET_PARAMETERS,
                cmd_type: CMD_TYPE_ACK,
                sender_type: SENDER_LIDAR,
                data: &data,
            }
            .encode(&mut self.reply);
            self.commands.send_to(&self.reply, from)?;
            self.commands_answered += 1;
            served += 1;
        }
    }

    fn apply(&mut self, settings: &[Result<Setting, u16>]) -> SettingsAck {
        if let Some(Err(key)) = settings.iter().find(|s| s.is_err()) {
            return SettingsAck {
                ret_code: RET_UNSUPPORTED_KEY,
                error_key: *key,
            };
        }
        for setting in settings.iter().flatten() {
            match *setting {
                Setting::PointDataType(data_type) => self.packetizer.set_data_type(data_type),
                Setting::WorkModeNormal => {}
                Setting::ImuEnabled(on) => self.imu_enabled = on,
                Setting::PointDataHost(a) => {
                    self.point_host = SocketAddrV4::new(a.host_ip, a.host_port)
                }
                Setting::ImuDataHost(a) => {
                    self.imu_host = SocketAddrV4::new(a.host_ip, a.host_port)
                }
            }
        }
        SettingsAck {
            ret_code: 0,
            error_key: 0,
        }
    }
}
