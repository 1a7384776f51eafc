//! A bounding volume hierarchy: binned-SAH construction of a binary tree (in parallel with
//! rayon), collapsed into a 4-wide tree whose 128-byte nodes hold the f32 boxes of up to
//! four children in SoA form, so that one SSE pass slab-tests all four. The traversal is
//! iterative, nearest child first, with a fixed stack, and skips every subtree whose entry
//! distance is beyond the nearest hit so far.
//!
//! Precision: boxes are stored in f32 relative to the scene centre and padded outwards by
//! `R * 2^-19` (R = half diagonal of the scene), which covers every rounding of the f32
//! slab test, so the boxes are conservative and never cause a missed hit. Primitives are
//! intersected in f64 against the caller's exact ray, so ranges are f64-exact. The ray is
//! first clipped (in f64) against the padded root box and its f32 origin moved to the
//! entry point, so that a ray from far outside the scene keeps the same guarantee.

use super::primitive::{Prepared, Primitive};
use glam::{DVec3, Vec4};
use std::mem::MaybeUninit;

/// Most primitives in a leaf.
const MAX_LEAF: usize = 8;
/// SAH bins per axis.
const BINS: usize = 16;
/// Cost of visiting an interior node relative to one primitive test.
const COST_TRAVERSAL: f64 = 1.0;
const COST_INTERSECT: f64 = 1.0;
/// Below this depth the builder stops using SAH and splits at the median, which bounds the
/// binary depth by `SAH_DEPTH + 32`.
const SAH_DEPTH: usize = 40;
/// Traversal stack entries: a 4-wide node pushes at most 3, so `3 * depth + 1` suffice.
const STACK: usize = 256;
/// Subtrees larger than this are built in parallel.
const PARALLEL_MIN: usize = 16 * 1024;

/// Up to four child boxes, SoA: `b[axis][0]` holds the four lower bounds along the axis,
/// `b[axis][1]` the four upper bounds. A child with `count == 0` is the interior node
/// `child`; otherwise it is a leaf holding primitives `child .. child + count` of the
/// leaf-ordered arrays. Unused slots have inverted boxes that no ray enters.
#[repr(C, align(64))]
#[derive(Clone, Copy, Debug)]
struct Node {
    b: [[Vec4; 2]; 3],
    child: [u32; 4],
    count: [u32; 4],
}

/// No primitive found yet.
const NONE: u32 = u32::MAX;

type Stack = [MaybeUninit<Entry>; STACK];

/// One ray's traversal state (its stack is kept apart).
#[derive(Clone, Copy)]
struct Lane {
    o: DVec3,
    d: DVec3,
    tmin: f64,
    /// Ray parameter of the f32 frame's origin (the root box entry).
    t0: f64,
    ray_o: [Vec4; 3],
    inv: [Vec4; 3],
    near: [usize; 3],
    /// Boxes entered beyond this (f32 frame) cannot hold a nearer hit.
    limit: f32,
    best_t: f64,
    best: u32,
    strict: bool,
    cur: u32,
    cur_count: u32,
    sp: u32,
}

impl Lane {
    const IDLE: Lane = Lane {
        o: DVec3::ZERO,
        d: DVec3::ZERO,
        tmin: 0.0,
        t0: 0.0,
        ray_o: [Vec4::ZERO; 3],
        inv: [Vec4::ZERO; 3],
        near: [0; 3],
        limit: 0.0,
        best_t: 0.0,
        best: NONE,
        strict: false,
        cur: 0,
        cur_count: 0,
        sp: 0,
    };

    fn found(&self) -> Option<Found> {
        (self.best != NONE).then_some(Found {
            t: self.best_t,
            slot: self.best,
        })
    }
}

/// The box-frame traversal limit for a ray parameter t, rounded up.
#[inline(always)]
fn local_limit(t: f64, t0: f64) -> f32 {
    const SLACK: f32 = 1.0 + 1.0 / (1u32 << 20) as f32;
    ((t - t0) as f32) * SLACK
}

/// A traversal stack entry: a child reference and its entry distance.
#[derive(Clone, Copy)]
struct Entry {
    child: u32,
    count: u32,
    t: f32,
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

#[derive(Clone, Copy)]
struct Bin {
    lo: DVec3,
    hi: DVec3,
    n: usize,
}

impl Bin {
    const EMPTY: Bin = Bin {
        lo: DVec3::INFINITY,
        hi: DVec3::NEG_INFINITY,
        n: 0,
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
                }
            }
        }
        let parent_area = half_area(lo, hi).max(f64::MIN_POSITIVE);
        for a in 0..3 {
            if scale[a] == 0.0 {
                continue;
            }
            let bins = &bins[a];
            // Right sweep: area and count of bins i.. .
            let mut right_area = [0.0; BINS];
            let mut right_n = [0usize; BINS];
            let (mut rlo, mut rhi, mut rn) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0);
            for i in (1..BINS).rev() {
                rlo = rlo.min(bins[i].lo);
                rhi = rhi.max(bins[i].hi);
                rn += bins[i].n;
                right_area[i] = half_area(rlo, rhi);
                right_n[i] = rn;
            }
            let (mut llo, mut lhi, mut ln) = (DVec3::INFINITY, DVec3::NEG_INFINITY, 0);
            for i in 0..BINS - 1 {
                llo = llo.min(bins[i].lo);
                lhi = lhi.max(bins[i].hi);
                ln += bins[i].n;
                let rn = right_n[i + 1];
                if ln == 0 || rn == 0 {
                    continue;
                }
                let cost = COST_TRAVERSAL
                    + COST_INTERSECT
                        * (half_area(llo, lhi) * ln as f64 + right_area[i + 1] * rn as f64)
                        / parent_area;
                if best.is_none_or(|b| cost < b.2) {
                    best = Some((a, i, cost));
                }
            }
        }
    }

    let leaf_cost = COST_INTERSECT * n as f64;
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
    /// Emits the 4-wide node for a binary interior node with these children: the child
    /// of largest surface area that is interior is replaced by its own two children until
    /// there are four. Returns the node's index.
    fn emit<'a>(&mut self, children: &'a [BuildNode; 2], depth: usize) -> u32 {
        self.depth = self.depth.max(depth);
        let mut kids: Vec<&'a BuildNode> = vec![&children[0], &children[1]];
        while kids.len() < 4 {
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
            b: [[Vec4::splat(f32::MAX), Vec4::splat(-f32::MAX)]; 3],
            child: [0; 4],
            count: [0; 4],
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
        // A node step pushes at most three entries, so the stack holds at most
        // 3 * depth. Cannot fail: the binary depth is at most SAH_DEPTH + 32 and
        // collapsing it to four children does not deepen it.
        assert!(
            3 * depth < STACK,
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

    /// Sets up the traversal of the ray o + t d for t in (tmin, tmax] (t < tmax strictly
    /// if `strict`); None if it misses the root box. Inputs must be finite, tmin <= tmax.
    #[inline(always)]
    fn start(&self, o: DVec3, d: DVec3, tmin: f64, tmax: f64, strict: bool) -> Option<Lane> {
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
        Some(Lane {
            o,
            d,
            tmin,
            t0,
            ray_o: [start.x as f32, start.y as f32, start.z as f32].map(Vec4::splat),
            // Which bound is met first along each axis: the lower one if the ray goes up.
            near: inv.map(|i| usize::from(i < 0.0)),
            inv: inv.map(Vec4::splat),
            limit: local_limit(t1, t0),
            best_t: tmax,
            best: NONE,
            strict,
            cur: 0,
            cur_count: 0,
            sp: 0,
        })
    }

    /// Advances the traversal by one node or one leaf; true when it has finished.
    #[inline(always)]
    fn step<const ANY: bool>(&self, lane: &mut Lane, stack: &mut Stack) -> bool {
        let (mut cur, mut cur_count, mut sp) = (lane.cur, lane.cur_count, lane.sp as usize);
        'pop: {
            if cur_count == 0 {
                let node = &self.nodes[cur as usize];
                let (ray_o, inv, near) = (&lane.ray_o, &lane.inv, &lane.near);
                let slab = |a: usize, which: usize| (node.b[a][which] - ray_o[a]) * inv[a];
                let tn = slab(0, near[0])
                    .max(slab(1, near[1]))
                    .max(slab(2, near[2]).max(Vec4::ZERO));
                let tf = slab(0, 1 - near[0])
                    .min(slab(1, 1 - near[1]))
                    .min(slab(2, 1 - near[2]).min(Vec4::splat(lane.limit)));
                let mask = tn.cmple(tf).bitmask();
                if mask == 0 {
                    break 'pop;
                }
                let k0 = mask.trailing_zeros() as usize;
                let rest = mask & (mask - 1);
                if rest == 0 {
                    // One child.
                    (cur, cur_count) = (node.child[k0], node.count[k0]);
                } else if rest & (rest - 1) == 0 {
                    // Two children: push the farther.
                    let tn = tn.to_array();
                    let k1 = rest.trailing_zeros() as usize;
                    let (near_k, far_k) = if tn[k0] <= tn[k1] { (k0, k1) } else { (k1, k0) };
                    stack[sp].write(Entry {
                        child: node.child[far_k],
                        count: node.count[far_k],
                        t: tn[far_k],
                    });
                    sp += 1;
                    (cur, cur_count) = (node.child[near_k], node.count[near_k]);
                } else {
                    // Three or four: push all but the nearest, farthest first.
                    let tn = tn.to_array();
                    let mut hit = [(0f32, 0usize); 4];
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
                }
                (lane.cur, lane.cur_count, lane.sp) = (cur, cur_count, sp as u32);
                return false;
            } else {
                let first = cur as usize;
                let leaf = &self.prims[first..first + cur_count as usize];
                let mut found = false;
                for (k, p) in leaf.iter().enumerate() {
                    let t = p.intersect(lane.o, lane.d, lane.tmin);
                    let accept = if lane.best == NONE && !lane.strict {
                        t <= lane.best_t
                    } else {
                        t < lane.best_t
                    };
                    if accept {
                        lane.best_t = t;
                        lane.best = (first + k) as u32;
                        found = true;
                        if ANY {
                            return true;
                        }
                    }
                }
                if found {
                    lane.limit = local_limit(lane.best_t, lane.t0);
                }
            }
        }
        // Pop the next entry that can still hold a nearer hit.
        loop {
            if sp == 0 {
                return true;
            }
            sp -= 1;
            // SAFETY: entries below `sp` have all been written.
            let e = unsafe { stack[sp].assume_init() };
            if e.t <= lane.limit {
                (lane.cur, lane.cur_count, lane.sp) = (e.child, e.count, sp as u32);
                return false;
            }
        }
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
        let mut lane = self.start(o, d, tmin, tmax, strict)?;
        let mut stack = [MaybeUninit::<Entry>::uninit(); STACK];
        while !self.step::<ANY>(&mut lane, &mut stack) {}
        lane.found()
    }

    /// Nearest hits of the rays of `rays`, traversed `LANES` at a time, interleaved node by
    /// node so that the processor overlaps their latencies.
    #[inline]
    pub(crate) fn traverse_many(&self, rays: &mut impl RaySource) {
        const LANES: usize = 4;
        let n = rays.len();
        let mut stacks: [Stack; LANES] = [[MaybeUninit::<Entry>::uninit(); STACK]; LANES];
        let mut lanes = [Lane::IDLE; LANES];
        let mut ray_of = [usize::MAX; LANES];
        let mut next = 0;
        let mut active = 0;
        for k in 0..LANES {
            if self.refill(rays, &mut next, n, &mut lanes[k]) {
                ray_of[k] = next - 1;
                active += 1;
            }
        }
        while active > 0 {
            for k in 0..LANES {
                if ray_of[k] == usize::MAX {
                    continue;
                }
                if self.step::<false>(&mut lanes[k], &mut stacks[k]) {
                    rays.done(ray_of[k], lanes[k].found());
                    if self.refill(rays, &mut next, n, &mut lanes[k]) {
                        ray_of[k] = next - 1;
                    } else {
                        ray_of[k] = usize::MAX;
                        active -= 1;
                    }
                }
            }
        }
    }

    /// Starts the next ray (from `*next`) that enters the root box in `lane`; rays that
    /// do not are done at once. False when there are no more rays.
    #[inline(always)]
    fn refill(
        &self,
        rays: &mut impl RaySource,
        next: &mut usize,
        n: usize,
        lane: &mut Lane,
    ) -> bool {
        while *next < n {
            let i = *next;
            *next += 1;
            match rays
                .ray(i)
                .and_then(|(o, d, tmin, tmax, strict)| self.start(o, d, tmin, tmax, strict))
            {
                Some(l) => {
                    *lane = l;
                    return true;
                }
                None => rays.done(i, None),
            }
        }
        false
    }
}

/// The rays of [`Bvh::traverse_many`] and where their results go.
pub(crate) trait RaySource {
    fn len(&self) -> usize;
    /// Ray i as (origin, dir, tmin, tmax, strict), or None to skip it.
    fn ray(&mut self, i: usize) -> Option<(DVec3, DVec3, f64, f64, bool)>;
    /// The result for ray i, in no particular order.
    fn done(&mut self, i: usize, found: Option<Found>);
}
