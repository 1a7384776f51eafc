//! Ray casting against scene geometry.
//!
//! A [`Geometry`] holds triangles, spheres, open cylinders and disks (surfels of imported
//! maps) in a binned-SAH BVH, plus optional infinite planes, and returns the first hit of a
//! ray exactly: primitives are intersected in f64 against the caller's ray, and the BVH's
//! f32 boxes are padded so that they never hide a hit (see `bvh`). Occlusion is exact: the
//! nearest surface with t in (min_range, max_range] wins.

mod bvh;
mod geometry;
mod primitive;
#[cfg(test)]
mod tests;

pub use geometry::{Geometry, GeometryError, Hit};
pub use primitive::Primitive;
