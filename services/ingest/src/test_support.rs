//! Builders shared by the unit tests.

use core::f64::consts::TAU;

use aeos_types::{Encoder, LidarPacket, LidarScan, RawEncoder, RawLidarPoint, Stage};
use bytemuck::Zeroable;

use crate::{Ingest, IngestConfig};

pub const MS: u64 = 1_000_000;
pub const TICKS_PER_REV: u32 = 1 << 20;

/// A return at `offset_ns` after its packet's time.
pub fn point(x: f32, y: f32, z: f32, offset_ns: u32) -> RawLidarPoint {
    RawLidarPoint {
        x,
        y,
        z,
        intensity: 1.0,
        offset_ns,
        tag: 0,
    }
}

/// A valid return 5 m ahead.
pub fn valid(offset_ns: u32) -> RawLidarPoint {
    point(5.0, 0.0, 0.0, offset_ns)
}

pub fn packet(time_ns: u64, points: &[RawLidarPoint]) -> Box<LidarPacket> {
    let mut packet = bytemuck::zeroed_box::<LidarPacket>();
    packet.trace.origin_time_ns = time_ns;
    packet.trace.stamp(Stage::Source, time_ns + 1);
    packet.time_ns = time_ns;
    packet.sensor_id = 3;
    packet.len = points.len() as u32;
    packet.points[..points.len()].copy_from_slice(points);
    packet
}

pub fn encoder(time_ns: u64, ticks: u32) -> RawEncoder {
    RawEncoder {
        trace: aeos_types::Trace::zeroed(),
        time_ns,
        ticks,
        ticks_per_rev: TICKS_PER_REV,
    }
}

/// The encoder reading of a rotor at `angle` radians, rounded to the nearest tick.
pub fn encoder_at_angle(time_ns: u64, angle: f64) -> RawEncoder {
    let ticks = (angle.rem_euclid(TAU) / TAU * f64::from(TICKS_PER_REV)).round() as u64;
    encoder(time_ns, (ticks % u64::from(TICKS_PER_REV)) as u32)
}

pub fn ingest(config: IngestConfig) -> Ingest {
    Ingest::new(config).expect("valid config")
}

pub fn push_encoder(ingest: &mut Ingest, raw: &RawEncoder) {
    let mut out = Encoder::zeroed();
    ingest
        .push_encoder(raw, &mut out)
        .expect("valid encoder sample");
}

/// Every scan that is ready now.
pub fn take_all(ingest: &mut Ingest) -> Vec<Box<LidarScan>> {
    let mut scans = Vec::new();
    loop {
        let mut scan = bytemuck::zeroed_box::<LidarScan>();
        if !ingest.take_scan(&mut scan) {
            return scans;
        }
        scans.push(scan);
    }
}

/// Finishes the stream and returns the remaining scans.
pub fn finish_all(ingest: &mut Ingest) -> Vec<Box<LidarScan>> {
    ingest.finish();
    take_all(ingest)
}

/// Counts the allocations of the threads that ask for it, so that a test can check that
/// the hot path allocates nothing while other tests run beside it.
mod allocation_counter {
    use std::alloc::{GlobalAlloc, Layout, System};
    use std::cell::Cell;

    struct CountingAllocator;

    thread_local! {
        static COUNTING: Cell<bool> = const { Cell::new(false) };
        static ALLOCATIONS: Cell<u64> = const { Cell::new(0) };
    }

    fn count() {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.with(|n| n.set(n.get() + 1));
        }
    }

    // SAFETY: forwards to the system allocator; the counters are const-initialised
    // thread-locals without destructors, so touching them never allocates.
    unsafe impl GlobalAlloc for CountingAllocator {
        unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
            count();
            // SAFETY: the caller's arguments, passed on to the system allocator unchanged.
            unsafe { System.alloc(layout) }
        }
        unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
            count();
            // SAFETY: the caller's arguments, passed on to the system allocator unchanged.
            unsafe { System.alloc_zeroed(layout) }
        }
        unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
            count();
            // SAFETY: the caller's arguments, passed on to the system allocator unchanged.
            unsafe { System.realloc(ptr, layout, new_size) }
        }
        unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
            // SAFETY: the caller's arguments, passed on to the system allocator unchanged.
            unsafe { System.dealloc(ptr, layout) }
        }
    }

    #[global_allocator]
    static ALLOCATOR: CountingAllocator = CountingAllocator;

    /// Runs `f` and returns how many allocations this thread made meanwhile.
    pub fn allocations_during(f: impl FnOnce()) -> u64 {
        let before = ALLOCATIONS.with(Cell::get);
        COUNTING.with(|c| c.set(true));
        f();
        COUNTING.with(|c| c.set(false));
        ALLOCATIONS.with(Cell::get) - before
    }
}

pub use allocation_counter::allocations_during;
