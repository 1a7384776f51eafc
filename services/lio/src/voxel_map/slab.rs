//! The voxels' point storage: fixed-stride slots in chunks, so that a voxel's points sit
//! inline (one cache miss per voxel, no allocation per voxel), freed slots reused, and each
//! slot's LRU stamp.

use glam::DVec3;

/// A stored voxel: where its points are and how many.
#[derive(Debug, Clone, Copy)]
pub(super) struct Voxel {
    pub(super) slot: u32,
    pub(super) len: u32,
}

/// Voxels' point storage: fixed-stride slots in chunks (growing never moves points), freed
/// slots reused, and each slot's LRU stamp. A voxel allowed more points than the stride
/// keeps the rest in a per-slot overflow vector.
#[derive(Debug, Clone)]
pub(super) struct Slots {
    pub(super) stride: usize,
    pub(super) chunks: Vec<Box<[DVec3]>>,
    /// Value of the map's update counter when a point last fell into the slot's voxel.
    pub(super) stamps: Vec<u64>,
    pub(super) free: Vec<u32>,
    pub(super) overflow: Vec<Vec<DVec3>>,
    pub(super) spills: bool,
}

/// Slots per chunk of [`Slots`].
const CHUNK_SLOTS: usize = 1024;

impl Slots {
    pub(super) fn new(stride: usize, spills: bool) -> Self {
        Self {
            stride,
            chunks: Vec::new(),
            stamps: Vec::new(),
            free: Vec::new(),
            overflow: Vec::new(),
            spills,
        }
    }

    pub(super) fn allocate(&mut self, stamp: u64) -> u32 {
        if let Some(slot) = self.free.pop() {
            self.stamps[slot as usize] = stamp;
            return slot;
        }
        let slot = self.stamps.len();
        if slot.is_multiple_of(CHUNK_SLOTS) {
            self.chunks
                .push(vec![DVec3::ZERO; CHUNK_SLOTS * self.stride].into_boxed_slice());
        }
        self.stamps.push(stamp);
        if self.spills {
            self.overflow.push(Vec::new());
        }
        slot as u32
    }

    pub(super) fn release(&mut self, slot: u32) {
        if self.spills {
            self.overflow[slot as usize].clear();
        }
        self.free.push(slot);
    }

    pub(super) fn clear(&mut self) {
        self.free.clear();
        self.free.extend((0..self.stamps.len() as u32).rev());
        for o in &mut self.overflow {
            o.clear();
        }
    }

    #[inline]
    pub(super) fn inline_points(&self, voxel: Voxel) -> &[DVec3] {
        let slot = voxel.slot as usize;
        let start = (slot % CHUNK_SLOTS) * self.stride;
        let len = (voxel.len as usize).min(self.stride);
        &self.chunks[slot / CHUNK_SLOTS][start..start + len]
    }

    /// Asks the cache for a voxel's inline points, to be read soon.
    #[inline]
    pub(super) fn prefetch(&self, voxel: Voxel) {
        let points = self.inline_points(voxel);
        let bytes = std::mem::size_of_val(points);
        let start = points.as_ptr().cast::<u8>();
        for offset in (0..bytes).step_by(64) {
            prefetch_line(start.wrapping_add(offset));
        }
    }

    #[inline]
    pub(super) fn overflow_points(&self, voxel: Voxel) -> &[DVec3] {
        if voxel.len as usize > self.stride {
            &self.overflow[voxel.slot as usize]
        } else {
            &[]
        }
    }

    pub(super) fn push(&mut self, voxel: Voxel, p: DVec3) {
        let slot = voxel.slot as usize;
        let at = voxel.len as usize;
        if at < self.stride {
            self.chunks[slot / CHUNK_SLOTS][(slot % CHUNK_SLOTS) * self.stride + at] = p;
        } else {
            self.overflow[slot].push(p);
        }
    }
}

/// A hint to load the cache line at `p` (nothing on other targets).
#[inline(always)]
fn prefetch_line(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: prefetching has no effect on memory and does not fault on any address.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>(p.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}
