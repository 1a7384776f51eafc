//! Ray casting against scene geometry.
//!
//! A [`Geometry`] holds triangles, spheres, open cylinders and disks (surfels of imported
//! maps) in a BVH, plus optional infinite planes, and returns the first hit of a ray
//! exactly. Occlusion is exact: the nearest surface with t in (min_range, max_range] wins.
//!
//! - Primitives are intersected in f64 against the caller's ray, so ranges are exact to a
//!   few ulps of the coordinates anywhere (measured against closed forms, with scenes up
//!   to 2.8 km from the origin: at most 6e-12 relative, about 1e-13 m absolute). Triangles
//!   overlap their neighbours by 1e-10 of an edge, so that a ray through a shared edge or
//!   vertex of a closed mesh never slips through.
//! - The BVH (binned SAH with per-kind intersection costs, built in parallel with rayon,
//!   collapsed to 8-wide nodes) keeps f32 boxes relative to the scene centre, padded so
//!   that the f32 slab test can never miss a hit. The slab test runs 8-wide on AVX when
//!   the processor has it (detected at build time), else as two 4-wide SSE/NEON passes;
//!   both give bit-identical results.
//! - Casting allocates nothing: the traversal stack is a fixed array on the call stack.

// `!(a <= b)` is deliberate throughout: it is true for NaN, which must be rejected.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

mod bvh;
mod geometry;
mod primitive;
#[cfg(test)]
mod tests;

pub use geometry::{Geometry, GeometryError, Hit};
pub use primitive::Primitive;
