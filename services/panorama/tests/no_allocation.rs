//! After construction, pushing scans and building panoramas allocates nothing.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use aeos_panorama::{PanoramaBuilder, PanoramaConfig};
use aeos_types::{Panorama, RegisteredScan, RigidTransform, WorldPoint, SCAN_MAX_POINTS};

struct CountingAllocator;

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

// SAFETY: every call is passed on to the system allocator unchanged.
unsafe impl GlobalAlloc for CountingAllocator {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        if COUNTING.with(Cell::get) {
            ALLOCATIONS.with(|a| a.set(a.get() + 1));
        }
        // SAFETY: the caller's layout, passed on as GlobalAlloc::alloc requires.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: ptr and layout came from System.alloc above, as dealloc requires.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static ALLOCATOR: CountingAllocator = CountingAllocator;

#[test]
fn push_and_build_allocate_nothing() {
    let config = PanoramaConfig {
        max_points: 50_000,
        ..Default::default()
    };
    let mut builder = PanoramaBuilder::new(config).expect("valid config");
    let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
    let mut panorama = bytemuck::zeroed_box::<Panorama>();
    let pose =
        RigidTransform::from_position_xyzw([0.5, -0.2, 0.1], [0.0, 0.0, 0.38268343, 0.92387953]);

    COUNTING.with(|c| c.set(true));
    for k in 0..30u64 {
        scan.time_ns = k * 100_000_000;
        scan.len = SCAN_MAX_POINTS as u32;
        for (i, p) in scan.points.iter_mut().enumerate() {
            let angle = (i as f32 + k as f32 * 0.37) * 0.001;
            let x = if i % 97 == 0 {
                f32::NAN
            } else {
                4.0 * angle.cos()
            };
            *p = WorldPoint {
                x,
                y: 4.0 * angle.sin(),
                z: (i % 50) as f32 * 0.05 - 1.0,
                intensity: 0.0,
            };
        }
        builder.push_scan(&scan);
        builder
            .build(&pose, scan.time_ns, &mut panorama)
            .expect("valid pose");
    }
    COUNTING.with(|c| c.set(false));
    assert_eq!(ALLOCATIONS.with(Cell::get), 0);
    assert!(builder.local_map().counters().non_finite_points > 0);
}
