//! The ingest stage's packet assembler, IMU normaliser and rotor track on an arbitrary
//! stream of raw messages: each input is a sequence of (kind byte, length byte, bytes), the
//! bytes laid over a zeroed message of that kind (a packet's `len` and times included).

use aeos_ingest::{Ingest, IngestConfig};
use aeos_types::{Encoder, Imu, LidarPacket, LidarScan, RawEncoder, RawImu};
use bytemuck::Zeroable;

fn overlay<T: bytemuck::Pod>(message: &mut T, bytes: &[u8]) {
    let target = bytemuck::bytes_of_mut(message);
    let n = bytes.len().min(target.len());
    // Past the trace (its stamps do not matter here), so that the times and counts are hit.
    let start = core::mem::size_of::<aeos_types::Trace>().min(target.len() - n);
    target[start..start + n].copy_from_slice(&bytes[..n]);
}

pub fn run(data: &[u8]) {
    let Ok(mut ingest) = Ingest::new(IngestConfig::default()) else {
        return;
    };
    let mut packet: Box<LidarPacket> = bytemuck::zeroed_box();
    let mut scan: Box<LidarScan> = bytemuck::zeroed_box();
    let (mut imu_out, mut encoder_out) = (Imu::zeroed(), Encoder::zeroed());
    let mut rest = data;
    while let [kind, len, tail @ ..] = rest {
        let n = (*len as usize * 4).min(tail.len());
        let (bytes, next) = tail.split_at(n);
        rest = next;
        match kind % 4 {
            0 => {
                let mut raw = RawImu::zeroed();
                overlay(&mut raw, bytes);
                let _ = ingest.push_imu(&raw, &mut imu_out);
            }
            1 => {
                let mut raw = RawEncoder::zeroed();
                overlay(&mut raw, bytes);
                let _ = ingest.push_encoder(&raw, &mut encoder_out);
            }
            2 => {
                *packet = LidarPacket::zeroed();
                overlay(&mut *packet, bytes);
                let _ = ingest.push_packet(&packet);
            }
            _ => ingest.release_pending(),
        }
        while ingest.take_scan(&mut scan) {}
    }
    ingest.finish();
    while ingest.take_scan(&mut scan) {}
}
