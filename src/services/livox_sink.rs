//! `aeos replay --livox-udp`: a flight's LiDAR packets and IMU samples sent as a Mid-360
//! sends them, from the sensor's ports on loopback to `[livox]`'s host ports, for the real
//! driver to receive. The replay treats them as two more publishers: a topic "has a
//! subscriber" once the driver has configured the emulated sensor.

use std::cell::RefCell;
use std::net::Ipv4Addr;
use std::rc::Rc;

use aeos_bus::{BusError, BytePublisher, PublisherStats};
use aeos_livox::emulator::Mid360Emulator;
use aeos_livox::{LivoxConfig, TimestampType};
use aeos_types::{LidarPacket, MessageKind, RawImu};
use anyhow::Context;

/// The two sinks (`sensor/lidar`, `sensor/imu`) over one emulated sensor.
pub fn livox_sinks(config: &LivoxConfig) -> anyhow::Result<Vec<Box<dyn BytePublisher>>> {
    let emulator = Mid360Emulator::bind(Ipv4Addr::LOCALHOST, config, TimestampType::Ptp)
        .context("replay: the Mid-360's ports on 127.0.0.1 for --livox-udp")?;
    let shared = Rc::new(RefCell::new(Shared {
        emulator,
        packet: bytemuck::zeroed_box(),
    }));
    Ok(vec![
        Box::new(LivoxSink {
            kind: MessageKind::LidarPacket,
            shared: Rc::clone(&shared),
            sent: 0,
        }),
        Box::new(LivoxSink {
            kind: MessageKind::RawImu,
            shared,
            sent: 0,
        }),
    ])
}

struct Shared {
    emulator: Mid360Emulator,
    packet: Box<LidarPacket>,
}

struct LivoxSink {
    kind: MessageKind,
    shared: Rc<RefCell<Shared>>,
    sent: u64,
}

fn io_error(e: std::io::Error) -> BusError {
    BusError::Send {
        topic: "sensor/lidar as Mid-360 datagrams".to_string(),
        reason: e.to_string(),
    }
}

impl BytePublisher for LivoxSink {
    fn kind(&self) -> MessageKind {
        self.kind
    }

    fn publish_bytes(&mut self, bytes: &[u8]) -> Result<usize, BusError> {
        let mut shared = self.shared.borrow_mut();
        let Shared { emulator, packet } = &mut *shared;
        match self.kind {
            MessageKind::LidarPacket => {
                let out = bytemuck::bytes_of_mut(&mut **packet);
                let n = bytes.len().min(out.len());
                out[..n].copy_from_slice(&bytes[..n]);
                out[n..].fill(0);
                emulator.send_points(packet).map_err(io_error)?;
            }
            _ => {
                let mut sample: RawImu = bytemuck::Zeroable::zeroed();
                let out = bytemuck::bytes_of_mut(&mut sample);
                let n = bytes.len().min(out.len());
                out[..n].copy_from_slice(&bytes[..n]);
                emulator.send_imu(&sample).map_err(io_error)?;
            }
        }
        emulator.serve_commands().map_err(io_error)?;
        self.sent += 1;
        Ok(1)
    }

    /// One once the driver has configured the sensor (answering its command on the way).
    fn subscriber_count(&self) -> usize {
        let mut shared = self.shared.borrow_mut();
        if let Err(e) = shared.emulator.serve_commands() {
            tracing::warn!("replay: the emulated sensor's command port: {e}");
        }
        usize::from(shared.emulator.commands_answered() > 0)
    }

    fn wake_subscribers(&self) {}

    fn stats(&self) -> PublisherStats {
        PublisherStats {
            sent: self.sent,
            ..PublisherStats::default()
        }
    }
}
