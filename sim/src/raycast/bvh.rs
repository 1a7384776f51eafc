//! A bounding volume hierarchy: binned-SAH construction of a binary tree (in parallel with
//! rayon), collapsed into an 8-wide tree whose 256-byte nodes hold the f32 boxes of up to
//! eight children in SoA form, so that one AVX pass (or two SSE passes) slab-tests all
//! eight. The traversal is iterative, nearest child first, with a fixed stack, and skips
//! every subtree whose entry distance is beyond the nearest hit so far.
//!
//! Precision: boxes are stored in f32 relative to the scene centre and padded outwards by
//! `R * 2^-19` (R = half diagonal of the scene), which covers every rounding of the f32
//! slab test, so the boxes are conservative and never cause a missed hit. Primitives are
//! intersected in f64 against the caller's exact ray, so ranges are f64-exact. The ray is
//! first clipped (in f64) against the padded root box and its f32 origin moved to the
//! entry point, so that a ray from far outside the scene keeps the same guarantee.
//!
//! The AVX and SSE slab tests do the same f32 operations in the same order, so both give
//! bit-identical results.

use super::primitive::{Prepared, Primitive};
use glam::{DVec3, Vec4};
use std::mem::MaybeUninit;

/// Most primitives in a leaf.
const MAX_LEAF: usize = 8;
/// SAH bins per axis.
const BINS: usize = 16;
/// SAH cost of visiting a node, in units of one triangle test (tuned on the benchmark
/// scenes: a node visit, with its unpredictable branches, costs about three).
const COST_TRAVERSAL: f64 = 3.0;
/// Below this depth the builder stops using SAH and splits at the median, which bounds the
/// binary depth by `SAH_DEPTH + 32`.
const SAH_DEPTH: usize = 40;
/// Children per node.
const WIDTH: usize = 8;
/// Traversal stack entries: a node pushes at most WIDTH - 1, so `(WIDTH - 1) * depth`
/// suffice (under 4 KiB, so that no stack probe is needed).
const STACK: usize = 320;
/// Subtrees larger than this are built in parallel.
const PARALLEL_MIN: usize = 16 * 1024;

/// Up to eight child boxes, SoA: `b[axis][0]` holds the eight lower bounds along the axis,
/// `b[axis][1]` the eight upper bounds. A child with `count == 0` is the interior node
/// `child`; otherwise it is a leaf holding primitives `child .. child + count` of the
/// leaf-ordered arrays. Unused slots have inverted boxes that no ray enters.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug)]
struct Node {
    b: [[[f32; WIDTH]; 2]; 3],
    child: [u32; WIDTH],
    count: [u32; WIDTH],
}

/// A traversal stack entry: a child reference and its entry distance.
#[derive(Clone, Copy)]
struct Entry {
    child: u32,
    count: u32,
    t: f32,
}

/// The f32 ray of the slab tests, in the box frame.
struct Ray32 {
    o: [f32; 3],
    inv: [f32; 3],
    /// Which bound (0 lower, 1 upper) is met first along each axis.
    near: [usize; 3],
}

/// A slab test of the eight child boxes of a node: the mask of children entered with
/// t in [0, limit] and their entry distances.
trait SlabTest {
    /// # Safety
    /// The implementation's target features must be available.
    unsafe fn test(node: &Node, ray: &Ray32, limit: f32) -> (u32, [f32; WIDTH]);
}

/// Portable: two 4-wide passes with glam (SSE2 on x86_64, NEON on aarch64).
struct Portable;

impl SlabTest for Portable {
    #[inline(always)]
    unsafe fn test(node: &Node, ray: &Ray32, limit: f32) -> (u32, [f32; WIDTH]) {
        let mut mask = 0;
        let mut tn = [0f32; WIDTH];
        for h in 0..WIDTH / 4 {
            let slab = |a: usize, which: usize| {
                (Vec4::from_slice(&node.b[a][which][4 * h..4 * h + 4]) - Vec4::splat(ray.o[a]))
                    * Vec4::splat(ray.inv[a])
            };
            let n = slab(0, ray.near[0])
                .max(slab(1, ray.near[1]))
                .max(slab(2, ray.near[2]).max(Vec4::ZERO));
            let f = slab(0, 1 - ray.near[0])
                .min(slab(1, 1 - ray.near[1]))
                .min(slab(2, 1 - ray.near[2]).min(Vec4::splat(limit)));
            mask |= n.cmple(f).bitmask() << (4 * h);
            n.write_to_slice(&mut tn[4 * h..4 * h + 4]);
        }
        (mask, tn)
    }
}

/// One 8-wide AVX pass: the same operations as [`Portable`], in the same order.
#[cfg(target_arch = "x86_64")]
struct Avx;

#[cfg(target_arch = "x86_64")]
impl SlabTest for Avx {
    #[inline]
    #[target_feature(enable = "avx")]
    unsafe fn test(node: &Node, ray: &Ray32, limit: f32) -> (u32, [f32; WIDTH]) {
        use std::arch::x86_64::*;
        // SAFETY (all intrinsics): AVX is enabled for this function; the loads read
        // [f32; 8] arrays of the node, and the store writes one.
        let slab = |a: usize, which: usize| {
            let b = _mm256_loadu_ps(node.b[a][which].as_ptr());
            _mm256_mul_ps(
                _mm256_sub_ps(b, _mm256_set1_ps(ray.o[a])),
                _mm256_set1_ps(ray.inv[a]),
            )
        };
        let n = _mm256_max_ps(
            _mm256_max_ps(slab(0, ray.near[0]), slab(1, ray.near[1])),
            _mm256_max_ps(slab(2, ray.near[2]), _mm256_setzero_ps()),
        );
        let f = _mm256_min_ps(
            _mm256_min_ps(slab(0, 1 - ray.near[0]), slab(1, 1 - ray.near[1])),
            _mm256_min_ps(slab(2, 1 - ray.near[2]), _mm256_set1_ps(limit)),
        );
        let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(n, f)) as u32;
        let mut tn = [0f32; WIDTH];
        _mm256_storeu_ps(tn.as_mut_ptr(), n);
        (mask, tn)
    }
}

pub(crate) struct Bvh {
    nodes: Vec<Node>,
    /// Primitives in leaf order.
    prims: Vec<Prepared>,
    /// Leaf order -> index in the caller's primitive list.
    index: Vec<u32>,
    /// Origin of the f32 box frame.
    center: DVec3,
    /// Padded root box, f64, world frame.
    root_lo: DVec3,
    root_hi: DVec3,
    depth: usize,
    /// Whether the AVX slab test can be used.
    #[cfg(target_arch = "x86_64")]
    avx: bool,
}

/// A primitive found by the traversal: its leaf-order slot and range.
pub(crate) struct Found {
    pub t: f64,
    pub slot: u32,
}

#[derive(Clone, Copy)]
struct BuildPrim {
    lo: DVec3,
    hi: DVec3,
    c: DVec3,
    cost: f64,
}

enum BuildNode {
    Leaf {
        lo: DVec3,
        hi: DVec3,
        start: usize,
        count: usize,
    },
    Inner {
        lo: DVec3,
        hi: DVec3,
        children: Box<[BuildNode; 2]>,
    },
}

impl BuildNode {
    fn bounds(&self) -> (DVec3, DVec3) {
        match self {
            BuildNode::Leaf { lo, hi, .. } | BuildNode::Inner { lo, hi, .. } => (*lo, *hi),
        }
    }
}

fn half_area(lo: DVec3, hi: DVec3) -> f64 {
    let e = (hi - lo).max(DVec3::ZERO);
    e.x * e.y + e.y * e.z + e.z * e.x
}

/// SAH cost of intersecting a primitive, in units of one triangle test (tuned on the
/// benchmark scenes: disks are cheap, cylinders need a square root and a division).
fn intersect_cost(p: &Primitive) -> f64 {
    match p {
        Primitive::Triangle { .. } => 1.0,
        Primitive::Disk { .. } => 0.6,
        Primitive::Sphere { .. } => 1.5,
        Primitive::Cylinder { .. } => 3.0,
    }
}

#[derive(Clone, Copy)]
struct Bin {
    lo: DVec3,
    hi: DVec3,
    n: usize,
    cost: f64,
}

impl Bin {
    const EMPTY: Bin = Bin {
        lo: DVec3::INFINITY,
        hi: DVec3::NEG_INFINITY,
        n: 0,
        cost: 0.0,
    };
}

fn bounds_of(prims: &[BuildPrim], idx: &[u32]) -> (DVec3, DVec3, DVec3, DVec3) {
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let (mut clo, mut chi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    for &i in idx {
        let p = &prims[i as usize];
        lo = lo.min(p.lo);
        hi = hi.max(p.hi);
        clo = clo.min(p.c);
        chi = chi.max(p.c);
    }
    (lo, hi, clo, chi)
}

#[inline]
fn bin_of(c: f64, cmin: f64, scale: f64) -> usize {
    (((c - cmin) * scale) as usize).min(BINS - 1)
}

fn build_rec(prims: &[BuildPrim], idx: &mut [u32], offset: usize, depth: usize) -> BuildNode {
    let n = idx.len();
    let (lo, hi, clo, chi) = bounds_of(prims, idx);
    let leaf = BuildNode::Leaf {
        lo,
        hi,
        start: offset,
        count: n,
    };
    if n <= 1 {
        return leaf;
    }
    let cext = chi - clo;

    // Binned SAH over all three axes.
    let mut best: Option<(usize, usize, f64)> = None; // (axis, last left bin, cost)
    if depth < SAH_DEPTH {
        let mut bins = [[Bin::EMPTY; BINS]; 3];
        let mut scale = [0.0; 3];
        for a in 0..3 {
            if cext[a] > 0.0 {
                scale[a] = BINS as f64 / cext[a];
            }
        }
        for &i in idx.iter() {
            let p = &prims[i as usize];
            for a in 0..3 {
                if scale[a] > 0.0 {
                    let b = &mut bins[a][bin_of(p.c[a], clo[a], scale[a])];
                    b.lo = b.lo.min(p.lo);
                    b.hi = b.hi.max(p.hi);
                    b.n += 1;
                    b.cost += p.cost;
                }
            }
        }
        let parent_area = half_area(lo, hi).max(f64::MIN_POSITIVE);
        for a in 0..3 {
            if scale[a] == 0.0 {
                continue;
            }
            let bins = &bins[a];
            // Right sweep: area, count and cost of bins i.. .
            let mut right_area = [0.0; BINS];
            let mut right_n = [0usize; BINS];
            let mut right_cost = [0.0; BINS];
            let (mut rlo, mut rhi, mut rn, mut rc) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0, 0.0);
            for i in (1..BINS).rev() {
                rlo = rlo.min(bins[i].lo);
                rhi = rhi.max(bins[i].hi);
                rn += bins[i].n;
                rc += bins[i].cost;
                right_area[i] = half_area(rlo, rhi);
                right_n[i] = rn;
                right_cost[i] = rc;
            }
            let (mut llo, mut lhi, mut ln, mut lc) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0, 0.0);
            for i in 0..BINS - 1 {
                llo = llo.min(bins[i].lo);
                lhi = lhi.max(bins[i].hi);
                ln += bins[i].n;
                lc += bins[i].cost;
                if ln == 0 || right_n[i + 1] == 0 {
                    continue;
                }
                let cost = COST_TRAVERSAL
                    + (half_area(llo, lhi) * lc + right_area[i + 1] * right_cost[i + 1])
                        / parent_area;
                if best.is_none_or(|b| cost < b.2) {
                    best = Some((a, i, cost));
                }
            }
        }
    }

    let leaf_cost: f64 = idx.iter().map(|&i| prims[i as usize].cost).sum();
    let mid = match best {
        Some((_, _, cost)) if n <= MAX_LEAF && leaf_cost <= cost => return leaf,
        Some((axis, split, _)) => {
            let scale = BINS as f64 / cext[axis];
            // Partition in place: bins <= split to the left.
            let (mut i, mut j) = (0, n);
            while i < j {
                if bin_of(prims[idx[i] as usize].c[axis], clo[axis], scale) <= split {
                    i += 1;
                } else {
                    j -= 1;
                    idx.swap(i, j);
                }
            }
            i
        }
        None if n <= MAX_LEAF => return leaf,
        None => 0,
    };
    let mid = if mid == 0 || mid == n {
        // No usable SAH split (coincident centroids, or the depth limit): object median
        // along the widest centroid axis.
        let axis = if cext.x >= cext.y && cext.x >= cext.z {
            0
        } else if cext.y >= cext.z {
            1
        } else {
            2
        };
        let m = n / 2;
        idx.select_nth_unstable_by(m, |&p, &q| {
            prims[p as usize].c[axis].total_cmp(&prims[q as usize].c[axis])
        });
        m
    } else {
        mid
    };

    let (left, right) = idx.split_at_mut(mid);
    let (l, r) = if n >= PARALLEL_MIN {
        rayon::join(
            || build_rec(prims, left, offset, depth + 1),
            || build_rec(prims, right, offset + mid, depth + 1),
        )
    } else {
        (
            build_rec(prims, left, offset, depth + 1),
            build_rec(prims, right, offset + mid, depth + 1),
        )
    };
    BuildNode::Inner {
        lo,
        hi,
        children: Box::new([l, r]),
    }
}

/// Next f32 towards -inf / +inf (f32::next_down/next_up need Rust 1.86).
fn next_down(x: f32) -> f32 {
    if x.is_nan() || x == f32::NEG_INFINITY {
        x
    } else if x == 0.0 {
        -f32::from_bits(1)
    } else if x > 0.0 {
        f32::from_bits(x.to_bits() - 1)
    } else {
        f32::from_bits(x.to_bits() + 1)
    }
}

fn next_up(x: f32) -> f32 {
    -next_down(-x)
}

/// Largest f32 <= x.
fn f32_down(x: f64) -> f32 {
    let f = x as f32;
    if f as f64 > x {
        next_down(f)
    } else {
        f
    }
}

/// Smallest f32 >= x.
fn f32_up(x: f64) -> f32 {
    let f = x as f32;
    if (f as f64) < x {
        next_up(f)
    } else {
        f
    }
}

struct Flattener {
    nodes: Vec<Node>,
    center: DVec3,
    pad: f64,
    depth: usize,
}

impl Flattener {
    /// Emits the 8-wide node for a binary interior node with these children: their
    /// children, then the child of largest surface area that is interior replaced by its
    /// own two children until there are eight. Returns the node's index.
    fn emit<'a>(&mut self, children: &'a [BuildNode; 2], depth: usize) -> u32 {
        self.depth = self.depth.max(depth);
        // First both children's children (so that every path descends at least two binary
        // levels per node, which bounds the depth and the stack), then greedily.
        let mut kids: Vec<&'a BuildNode> = Vec::with_capacity(WIDTH);
        for c in children {
            match c {
                BuildNode::Inner { children, .. } => kids.extend(children.iter()),
                leaf => kids.push(leaf),
            }
        }
        while kids.len() < WIDTH {
            let widest = kids
                .iter()
                .enumerate()
                .filter(|(_, k)| matches!(k, BuildNode::Inner { .. }))
                .max_by(|a, b| {
                    let (la, ha) = a.1.bounds();
                    let (lb, hb) = b.1.bounds();
                    half_area(la, ha).total_cmp(&half_area(lb, hb))
                })
                .map(|(i, _)| i);
            let Some(i) = widest else { break };
            let BuildNode::Inner { children, .. } = kids[i] else {
                unreachable!("filtered to interior nodes")
            };
            kids[i] = &children[0];
            kids.insert(i + 1, &children[1]);
        }

        let at = self.nodes.len();
        let mut node = Node {
            b: [[[f32::MAX; WIDTH], [-f32::MAX; WIDTH]]; 3],
            child: [0; WIDTH],
            count: [0; WIDTH],
        };
        for (k, kid) in kids.iter().enumerate() {
            let (l, h) = kid.bounds();
            let (l, h) = (l - self.center - self.pad, h - self.center + self.pad);
            for a in 0..3 {
                node.b[a][0][k] = f32_down(l[a]);
                node.b[a][1][k] = f32_up(h[a]);
            }
        }
        self.nodes.push(node);
        // Depth first: the first child's subtree directly follows its parent.
        for (k, kid) in kids.iter().enumerate() {
            let (child, count) = match kid {
                BuildNode::Leaf { start, count, .. } => (*start as u32, *count as u32),
                BuildNode::Inner { children, .. } => (self.emit(children, depth + 1), 0),
            };
            self.nodes[at].child[k] = child;
            self.nodes[at].count[k] = count;
        }
        at as u32
    }
}

impl Bvh {
    /// Builds over valid primitives (checked by the caller), at least one.
    pub(crate) fn build(primitives: &[Primitive]) -> Self {
        use rayon::prelude::*;
        let n = primitives.len();
        debug_assert!(n > 0 && n <= u32::MAX as usize);
        let build_prims: Vec<BuildPrim> = primitives
            .par_iter()
            .map(|p| {
                let (lo, hi) = p.bounds();
                BuildPrim {
                    lo,
                    hi,
                    c: (lo + hi) * 0.5,
                    cost: intersect_cost(p),
                }
            })
            .collect();
        let mut idx: Vec<u32> = (0..n as u32).collect();
        let mut root = build_rec(&build_prims, &mut idx, 0, 0);

        // The root must be an interior node: split a lone leaf into two (a single
        // primitive appears in both halves, which is harmless).
        if let BuildNode::Leaf {
            lo,
            hi,
            start,
            count,
        } = root
        {
            let half = count / 2;
            let part = |s: usize, c: usize| {
                let (l, h, _, _) = bounds_of(&build_prims, &idx[s..s + c]);
                BuildNode::Leaf {
                    lo: l,
                    hi: h,
                    start: s,
                    count: c,
                }
            };
            let (a, b) = if count == 1 {
                (part(start, 1), part(start, 1))
            } else {
                (part(start, half), part(start + half, count - half))
            };
            root = BuildNode::Inner {
                lo,
                hi,
                children: Box::new([a, b]),
            };
        }
        let (lo, hi) = root.bounds();
        let center = (lo + hi) * 0.5;
        let radius = ((hi - lo) * 0.5).length();
        let pad = radius * (2.0f64).powi(-19) + 1e-9;

        let mut flat = Flattener {
            nodes: Vec::with_capacity(2 * n / 3 + 1),
            center,
            pad,
            depth: 0,
        };
        let BuildNode::Inner { children, .. } = &root else {
            unreachable!("root made interior above")
        };
        flat.emit(children, 1);
        let depth = flat.depth;
        // A node step pushes at most WIDTH - 1 entries. Cannot fail: the binary depth is
        // at most SAH_DEPTH + 32 and each 8-wide node takes at least two binary levels, so
        // depth <= 37.
        assert!(
            (WIDTH - 1) * depth < STACK,
            "BVH depth {depth} exceeds the traversal stack"
        );

        let prims: Vec<Prepared> = idx
            .par_iter()
            .map(|&i| Prepared::new(&primitives[i as usize]))
            .collect();
        let mut nodes = flat.nodes;
        nodes.shrink_to_fit();
        Bvh {
            nodes,
            prims,
            index: idx,
            center,
            root_lo: lo - 2.0 * pad,
            root_hi: hi + 2.0 * pad,
            depth,
            #[cfg(target_arch = "x86_64")]
            avx: std::arch::is_x86_feature_detected!("avx"),
        }
    }

    /// Uses the portable slab test even where AVX is available (to test that both agree).
    #[cfg(test)]
    pub(crate) fn force_portable(&mut self) {
        #[cfg(target_arch = "x86_64")]
        {
            self.avx = false;
        }
    }

    pub(crate) fn node_count(&self) -> usize {
        self.nodes.len()
    }

    pub(crate) fn depth(&self) -> usize {
        self.depth
    }

    pub(crate) fn prim(&self, slot: u32) -> &Prepared {
        &self.prims[slot as usize]
    }

    pub(crate) fn original_index(&self, slot: u32) -> u32 {
        self.index[slot as usize]
    }

    /// Nearest (or, with `ANY`, any) primitive hit with t in (tmin, tmax] along o + t d
    /// (t < tmax strictly if `strict`). Inputs must be finite, tmin <= tmax.
    #[inline]
    pub(crate) fn traverse<const ANY: bool>(
        &self,
        o: DVec3,
        d: DVec3,
        tmin: f64,
        tmax: f64,
        strict: bool,
    ) -> Option<Found> {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: AVX was detected at build time.
            return unsafe { self.traverse_avx::<ANY>(o, d, tmin, tmax, strict) };
        }
        // SAFETY: the portable test needs no target feature.
        unsafe { self.traverse_with::<ANY, Portable>(o, d, tmin, tmax, strict) }
    }

    /// # Safety
    /// AVX must be available.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn traverse_avx<const ANY: bool>(
        &self,
        o: DVec3,
        d: DVec3,
        tmin: f64,
        tmax: f64,
        strict: bool,
    ) -> Option<Found> {
        // SAFETY: AVX is enabled here.
        unsafe { self.traverse_with::<ANY, Avx>(o, d, tmin, tmax, strict) }
    }

    /// # Safety
    /// `T`'s target features must be available.
    #[inline(always)]
    unsafe fn traverse_with<const ANY: bool, T: SlabTest>(
        &self,
        o: DVec3,
        d: DVec3,
        tmin: f64,
        tmax: f64,
        strict: bool,
    ) -> Option<Found> {
        // Clip against the padded root box in f64.
        let inv64 = DVec3::ONE / d;
        let mut t0 = tmin;
        let mut t1 = tmax;
        for a in 0..3 {
            if d[a] == 0.0 {
                if o[a] < self.root_lo[a] || o[a] > self.root_hi[a] {
                    return None;
                }
            } else {
                let ta = (self.root_lo[a] - o[a]) * inv64[a];
                let tb = (self.root_hi[a] - o[a]) * inv64[a];
                t0 = t0.max(ta.min(tb));
                t1 = t1.min(ta.max(tb));
            }
        }
        if !(t0 <= t1) {
            return None;
        }

        // f32 ray in the box frame, starting at the entry point. Inverse direction
        // components are clamped to +-1e20 (finite, so the slab test never makes a NaN).
        let start = o + d * t0 - self.center;
        let inv = |a: usize| -> f32 {
            if d[a].abs() < 1e-20 {
                1e20f32.copysign(d[a] as f32)
            } else {
                inv64[a] as f32
            }
        };
        let inv = [inv(0), inv(1), inv(2)];
        let ray = Ray32 {
            o: [start.x as f32, start.y as f32, start.z as f32],
            inv,
            near: inv.map(|i| usize::from(i < 0.0)),
        };
        const SLACK: f32 = 1.0 + 1.0 / (1u32 << 20) as f32;
        let local_limit = |t: f64| ((t - t0) as f32) * SLACK;
        let mut limit = local_limit(t1);

        let mut best_t = tmax;
        let mut best: Option<u32> = None;

        let mut stack = [MaybeUninit::<Entry>::uninit(); STACK];
        let mut sp = 0usize;
        let (mut cur, mut cur_count) = (0u32, 0u32);

        loop {
            if cur_count == 0 {
                let node = &self.nodes[cur as usize];
                // SAFETY: the caller guarantees T's target features.
                let (mask, tn) = unsafe { T::test(node, &ray, limit) };
                if mask != 0 {
                    let k0 = mask.trailing_zeros() as usize;
                    let rest = mask & (mask - 1);
                    if rest == 0 {
                        // One child.
                        (cur, cur_count) = (node.child[k0], node.count[k0]);
                        continue;
                    }
                    let k1 = rest.trailing_zeros() as usize;
                    if rest & (rest - 1) == 0 {
                        // Two: push the farther.
                        let (near, far) = if tn[k0] <= tn[k1] { (k0, k1) } else { (k1, k0) };
                        stack[sp].write(Entry {
                            child: node.child[far],
                            count: node.count[far],
                            t: tn[far],
                        });
                        sp += 1;
                        (cur, cur_count) = (node.child[near], node.count[near]);
                        continue;
                    }
                    // More: push all but the nearest, farthest first.
                    let mut hit = [(0f32, 0usize); WIDTH];
                    let mut n = 0;
                    let mut m = mask;
                    while m != 0 {
                        let k = m.trailing_zeros() as usize;
                        m &= m - 1;
                        // Insertion, descending by distance.
                        let mut j = n;
                        while j > 0 && hit[j - 1].0 < tn[k] {
                            hit[j] = hit[j - 1];
                            j -= 1;
                        }
                        hit[j] = (tn[k], k);
                        n += 1;
                    }
                    for &(t, k) in &hit[..n - 1] {
                        stack[sp].write(Entry {
                            child: node.child[k],
                            count: node.count[k],
                            t,
                        });
                        sp += 1;
                    }
                    let k = hit[n - 1].1;
                    (cur, cur_count) = (node.child[k], node.count[k]);
                    continue;
                }
            } else {
                let first = cur as usize;
                let leaf = &self.prims[first..first + cur_count as usize];
                let mut found = false;
                for (k, p) in leaf.iter().enumerate() {
                    let t = p.intersect(o, d, tmin);
                    let accept = if best.is_none() && !strict {
                        t <= best_t
                    } else {
                        t < best_t
                    };
                    if accept {
                        best_t = t;
                        best = Some((first + k) as u32);
                        found = true;
                        if ANY {
                            return best.map(|slot| Found { t, slot });
                        }
                    }
                }
                if found {
                    limit = local_limit(best_t);
                }
            }
            // Pop the next entry that can still hold a nearer hit.
            loop {
                if sp == 0 {
                    return best.map(|slot| Found { t: best_t, slot });
                }
                sp -= 1;
                // SAFETY: entries below `sp` have all been written.
                let e = unsafe { stack[sp].assume_init() };
                if e.t <= limit {
                    (cur, cur_count) = (e.child, e.count);
                    break;
                }
            }
        }
    }
}
