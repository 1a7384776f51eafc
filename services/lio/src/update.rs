//! The iterated Kalman update with point-to-plane residuals against the voxel map.
//!
//! For each deskewed point `p_B` (body frame at the scan's end) the map's nearest points
//! around `p_W = R p_B + t` give a local plane `n . x + d = 0`; the residual is
//! `r = n . p_W + d` and its Jacobian with respect to the error state (rotation error on
//! the right) is `[ -n^T R [p_B]x , n^T , 0 ... ]`. The update is iterated: residuals and
//! planes are recomputed at each new estimate until the correction is small.
//!
//! Directions of the pose that the planes do not constrain (the eigenvalues of the
//! information matrix below `degenerate_eigenvalue`) are reported and the correction is
//! projected off them, so that noise alone does not push the state along a tunnel's axis.

use glam::DVec3;
use nalgebra::{Matrix3, SMatrix, SVector, SymmetricEigen, UnitQuaternion, Vector3};

use crate::propagation::{block, skew, Covariance, NavState};
use crate::voxel_map::VoxelMap;

/// Settings of the update, with the defaults FAST-LIO-like systems use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateConfig {
    /// Neighbours for a plane (default 5).
    pub plane_points: usize,
    /// Farthest neighbour considered, m (default 0.5: with 0.5 m map voxels the search
    /// visits at most 27 of them).
    pub max_neighbour_distance: f64,
    /// A neighbour farther than this from its fitted plane makes the plane invalid, m
    /// (default 0.1).
    pub plane_thickness: f64,
    /// Residuals larger than this are outliers, m (default 0.5).
    pub max_residual: f64,
    /// Measurement noise, 1 sigma, m (default 0.03).
    pub point_sigma: f64,
    /// Iterations at most (default 4).
    pub max_iterations: usize,
    /// Converged when the correction is below this (rad and m, default 1e-4).
    pub convergence: f64,
    /// Eigenvalues of the 6x6 pose information below this mark a poorly constrained
    /// direction (default 50, in 1/m^2 and 1/rad^2 per sigma^2-scaled point).
    pub degenerate_eigenvalue: f64,
    /// Points used at most, about; a larger scan is subsampled evenly (default 1500).
    pub max_points: usize,
    /// The planes found in one iteration are kept for the next unless its correction was
    /// larger than this (rad and m, default 0.01): the search dominates the update's cost.
    pub reassociate_above: f64,
}

impl Default for UpdateConfig {
    fn default() -> Self {
        Self {
            plane_points: 5,
            max_neighbour_distance: 0.5,
            plane_thickness: 0.1,
            max_residual: 0.5,
            point_sigma: 0.03,
            max_iterations: 4,
            convergence: 1e-4,
            degenerate_eigenvalue: 50.0,
            max_points: 1500,
            reassociate_above: 0.01,
        }
    }
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateReport {
    pub iterations: usize,
    /// Iterations that searched the map for planes (the others reused the last planes).
    pub associations: usize,
    pub converged: bool,
    /// Points that found a valid plane in the last iteration.
    pub matched: usize,
    /// Norm of the last correction (rad and m together).
    pub last_correction: f64,
    /// How many pose directions were poorly constrained in the last iteration.
    pub degenerate_count: usize,
    /// The poorly constrained directions (unit 6-vectors: rotation, position), up to 6.
    pub weak_directions: [[f64; 6]; 6],
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UpdateError {
    #[error("no point of the scan found a plane in the map ({points} points tried)")]
    NoMatches { points: usize },
    #[error("the update produced a non-finite state")]
    NonFinite,
}

/// Scratch buffers, kept between scans so that an update allocates nothing.
#[derive(Debug, Default)]
pub struct UpdateScratch {
    /// The two threads' shares of the plane search.
    halves: [SearchHalf; 2],
    rows: Vec<(SVector<f64, 6>, f64)>,
    /// (point in the body frame, plane normal, plane offset) of each matched point.
    planes: Vec<(Vector3<f64>, Vector3<f64>, f64)>,
}

/// Refines `state` (a prediction with covariance `covariance`) with the scan's points.
pub fn iterated_update(
    state: &mut NavState,
    covariance: &mut Covariance,
    points_in_body: &[DVec3],
    map: &VoxelMap,
    config: &UpdateConfig,
    scratch: &mut UpdateScratch,
) -> Result<UpdateReport, UpdateError> {
    let prior = *state;
    let prior_information = covariance
        .try_inverse()
        .unwrap_or_else(|| Covariance::identity() * 1e-6);
    let inv_sigma2 = 1.0 / (config.point_sigma * config.point_sigma);
    let mut report = UpdateReport {
        iterations: 0,
        associations: 0,
        converged: false,
        matched: 0,
        last_correction: f64::INFINITY,
        degenerate_count: 0,
        weak_directions: [[0.0; 6]; 6],
    };
    let mut information = Covariance::zeros();
    let share = (config.max_points as f64 / points_in_body.len().max(1) as f64).min(1.0);
    for iteration in 0..config.max_iterations {
        if iteration == 0 || report.last_correction > config.reassociate_above {
            find_planes(state, points_in_body, share, map, config, scratch);
            report.associations += 1;
        }
        collect_rows(state, config, scratch);
        report.iterations = iteration + 1;
        report.matched = scratch.rows.len();
        if scratch.rows.is_empty() {
            return Err(UpdateError::NoMatches {
                points: points_in_body.len(),
            });
        }
        // Information form: (H^T R^-1 H + P^-1) dx = -H^T R^-1 r - P^-1 (x - x_prior).
        let mut hth = SMatrix::<f64, 6, 6>::zeros();
        let mut htr = SVector::<f64, 6>::zeros();
        for (h, r) in &scratch.rows {
            hth += h * h.transpose() * inv_sigma2;
            htr += h * (*r * inv_sigma2);
        }
        information = prior_information;
        let mut pose_block = information.fixed_view_mut::<6, 6>(0, 0);
        pose_block += hth;
        let difference = boxminus(state, &prior);
        let mut rhs = -(prior_information * difference);
        let mut rhs_pose = rhs.fixed_rows_mut::<6>(0);
        rhs_pose -= htr;
        let Some(mut correction) = information.cholesky().map(|c| c.solve(&rhs)) else {
            return Err(UpdateError::NonFinite);
        };
        report.degenerate_count = 0;
        for w in weak_directions(&hth, config.degenerate_eigenvalue) {
            report.weak_directions[report.degenerate_count] = w.into();
            report.degenerate_count += 1;
            let along = w.dot(&correction.fixed_rows::<6>(0));
            let mut pose = correction.fixed_rows_mut::<6>(0);
            pose -= w * along;
        }
        boxplus(state, &correction);
        if !state.is_finite() {
            return Err(UpdateError::NonFinite);
        }
        report.last_correction = correction.norm();
        if report.last_correction < config.convergence {
            report.converged = true;
            break;
        }
    }
    *covariance = information
        .try_inverse()
        .map(|p| (p + p.transpose()) * 0.5)
        .unwrap_or(*covariance);
    Ok(report)
}

/// Below this many scan points the plane search runs on one thread: splitting would cost
/// more than it saves.
const PARALLEL_SEARCH_POINTS: usize = 512;

/// The map plane under each of a `share` of the points at the current state, into
/// `scratch.planes` in the order of the points. The two halves of the scan are searched on
/// two threads (rayon) and joined in order, so the result does not depend on the threads.
fn find_planes(
    state: &NavState,
    points_in_body: &[DVec3],
    share: f64,
    map: &VoxelMap,
    config: &UpdateConfig,
    scratch: &mut UpdateScratch,
) {
    let search = PlaneSearch {
        rotation: state.rotation.to_rotation_matrix().into_inner(),
        position: state.position,
        share,
        map,
        config,
    };
    let [first, second] = &mut scratch.halves;
    if points_in_body.len() < PARALLEL_SEARCH_POINTS {
        search.run(points_in_body, 0, first);
        second.planes.clear();
    } else {
        let middle = points_in_body.len() / 2;
        let (head, tail) = points_in_body.split_at(middle);
        rayon::join(
            || search.run(head, 0, first),
            || search.run(tail, middle, second),
        );
    }
    scratch.planes.clear();
    scratch.planes.extend_from_slice(&first.planes);
    scratch.planes.extend_from_slice(&second.planes);
}

/// Buffers of one thread's share of the plane search.
#[derive(Debug, Default)]
struct SearchHalf {
    neighbours: Vec<(f64, DVec3)>,
    planes: Vec<(Vector3<f64>, Vector3<f64>, f64)>,
}

/// What the plane search of one state needs, shared by its threads.
struct PlaneSearch<'a> {
    rotation: Matrix3<f64>,
    position: Vector3<f64>,
    share: f64,
    map: &'a VoxelMap,
    config: &'a UpdateConfig,
}

impl PlaneSearch<'_> {
    /// Searches `points`, the scan's points from index `first_index` on. The points are
    /// picked by the golden-ratio sequence of their index in the scan, which spreads them
    /// evenly without the aliasing a fixed stride has on points in a regular order.
    fn run(&self, points: &[DVec3], first_index: usize, half: &mut SearchHalf) {
        half.planes.clear();
        let (map, config) = (self.map, self.config);
        // The query's voxel and its face neighbours hold every point within one voxel size
        // along the axes; a wider search (a large initial error) needs the exact one.
        let nearby_search = config.max_neighbour_distance <= map.config().voxel_size;
        const GOLDEN: f64 = 0.618_033_988_749_894_8;
        let to_world = |p: &DVec3| {
            let p_b = Vector3::new(p.x, p.y, p.z);
            let p_w = self.rotation * p_b + self.position;
            (p_b, DVec3::new(p_w.x, p_w.y, p_w.z))
        };
        let share = self.share;
        let mut picked = points
            .iter()
            .enumerate()
            .filter(|(i, _)| share >= 1.0 || ((first_index + *i) as f64 * GOLDEN).fract() < share)
            .map(|(_, p)| to_world(p))
            .peekable();
        while let Some((p_b, query)) = picked.next() {
            if nearby_search {
                // The next query's voxels load while this one's are searched.
                if let Some((_, next)) = picked.peek() {
                    map.prefetch_nearby(*next);
                }
                map.knn_nearby(
                    query,
                    config.plane_points,
                    config.max_neighbour_distance,
                    &mut half.neighbours,
                );
            } else {
                map.knn(
                    query,
                    config.plane_points,
                    config.max_neighbour_distance,
                    &mut half.neighbours,
                );
            }
            if half.neighbours.len() < config.plane_points {
                continue;
            }
            if let Some((normal, d)) = fit_plane(&half.neighbours, config.plane_thickness) {
                half.planes.push((p_b, normal, d));
            }
        }
    }
}

/// One (Jacobian row over the pose, residual) per matched point that is not an outlier.
fn collect_rows(state: &NavState, config: &UpdateConfig, scratch: &mut UpdateScratch) {
    scratch.rows.clear();
    let rotation = state.rotation.to_rotation_matrix().into_inner();
    for (p_b, normal, d) in &scratch.planes {
        let p_w = rotation * p_b + state.position;
        let residual = normal.dot(&p_w) + d;
        // Farther points may miss by more for the same angular error.
        let range = p_b.norm().max(1.0);
        if residual.abs() > config.max_residual || 1.0 - 0.9 * residual.abs() / range.sqrt() < 0.9 {
            continue;
        }
        let d_rotation = -(normal.transpose() * rotation * skew(p_b));
        let mut row = SVector::<f64, 6>::zeros();
        row.fixed_rows_mut::<3>(0)
            .copy_from(&d_rotation.transpose());
        row.fixed_rows_mut::<3>(3).copy_from(normal);
        scratch.rows.push((row, residual));
    }
}

/// The plane through the points (least squares, unit normal), if they spread over a
/// surface (not along a line, whose normal would be arbitrary) and all lie within
/// `thickness` of it.
pub fn fit_plane(points: &[(f64, DVec3)], thickness: f64) -> Option<(Vector3<f64>, f64)> {
    let n = points.len() as f64;
    let mean = points.iter().fold(Vector3::zeros(), |acc, (_, p)| {
        acc + Vector3::new(p.x, p.y, p.z)
    }) / n;
    let mut scatter = Matrix3::zeros();
    for (_, p) in points {
        let q = Vector3::new(p.x, p.y, p.z) - mean;
        scatter += q * q.transpose();
    }
    let (smallest, middle, normal) = smallest_eigen(&scatter)?;
    // Spread across the plane: at least about 2 cm in its second direction.
    if middle < 10.0 * smallest.max(0.0) || middle < n * 0.02 * 0.02 {
        return None;
    }
    let d = -normal.dot(&mean);
    let flat = points
        .iter()
        .all(|(_, p)| (normal.dot(&Vector3::new(p.x, p.y, p.z)) + d).abs() <= thickness);
    flat.then_some((normal, d))
}

/// The smallest and middle eigenvalues of a symmetric 3x3 matrix and the unit eigenvector
/// of the smallest, in closed form (the trigonometric solution of the characteristic cubic;
/// an iterative solver costs more than the rest of the plane fit). None when the two
/// smallest eigenvalues coincide, so that the eigenvector is not defined.
pub fn smallest_eigen(a: &Matrix3<f64>) -> Option<(f64, f64, Vector3<f64>)> {
    let q = a.trace() / 3.0;
    let p1 = a[(0, 1)].powi(2) + a[(0, 2)].powi(2) + a[(1, 2)].powi(2);
    let p2 = (a[(0, 0)] - q).powi(2) + (a[(1, 1)] - q).powi(2) + (a[(2, 2)] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if !(p > 1e-300) {
        return None;
    }
    let b = (a - Matrix3::identity() * q) / p;
    let r = (b.determinant() / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let largest = q + 2.0 * p * phi.cos();
    let smallest = q + 2.0 * p * (phi + 2.0 * std::f64::consts::FRAC_PI_3).cos();
    let middle = 3.0 * q - largest - smallest;
    let m = a - Matrix3::identity() * smallest;
    let (r0, r1, r2) = (
        m.row(0).transpose(),
        m.row(1).transpose(),
        m.row(2).transpose(),
    );
    let candidates = [r0.cross(&r1), r0.cross(&r2), r1.cross(&r2)];
    let best = candidates
        .iter()
        .max_by(|x, y| x.norm_squared().total_cmp(&y.norm_squared()))?;
    let norm = best.norm();
    if !(norm > 1e-12 * m.norm_squared().max(1e-300)) {
        return None;
    }
    Some((smallest, middle, best / norm))
}

/// Unit eigenvectors of the pose information whose eigenvalue is below `threshold`.
fn weak_directions(
    hth: &SMatrix<f64, 6, 6>,
    threshold: f64,
) -> impl Iterator<Item = SVector<f64, 6>> {
    let eigen = SymmetricEigen::new(*hth);
    (0..6)
        .filter(move |&i| eigen.eigenvalues[i] < threshold)
        .map(move |i| eigen.eigenvectors.column(i).into_owned())
}

/// `x (+) dx`: rotation on the right, the rest added.
pub fn boxplus(state: &mut NavState, dx: &SVector<f64, 15>) {
    let rotation = Vector3::new(
        dx[block::ROTATION],
        dx[block::ROTATION + 1],
        dx[block::ROTATION + 2],
    );
    state.rotation *= UnitQuaternion::from_scaled_axis(rotation);
    state.position += dx.fixed_rows::<3>(block::POSITION);
    state.velocity += dx.fixed_rows::<3>(block::VELOCITY);
    state.gyro_bias += dx.fixed_rows::<3>(block::GYRO_BIAS);
    state.accel_bias += dx.fixed_rows::<3>(block::ACCEL_BIAS);
}

/// `a (-) b`: the error state that takes `b` to `a`.
pub fn boxminus(a: &NavState, b: &NavState) -> SVector<f64, 15> {
    let mut dx = SVector::<f64, 15>::zeros();
    let rotation = (b.rotation.inverse() * a.rotation).scaled_axis();
    dx.fixed_rows_mut::<3>(block::ROTATION).copy_from(&rotation);
    dx.fixed_rows_mut::<3>(block::POSITION)
        .copy_from(&(a.position - b.position));
    dx.fixed_rows_mut::<3>(block::VELOCITY)
        .copy_from(&(a.velocity - b.velocity));
    dx.fixed_rows_mut::<3>(block::GYRO_BIAS)
        .copy_from(&(a.gyro_bias - b.gyro_bias));
    dx.fixed_rows_mut::<3>(block::ACCEL_BIAS)
        .copy_from(&(a.accel_bias - b.accel_bias));
    dx
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_form_eigen_matches_the_iterative_solver() {
        let mut seed = 7u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for _ in 0..1000 {
            let g = Matrix3::from_fn(|_, _| next());
            // Scatter-like: positive semidefinite, often with one small eigenvalue.
            let spread = Vector3::new(1.0, 0.5 + next(), 1e-4 * next().abs());
            let a = g * Matrix3::from_diagonal(&spread) * g.transpose();
            let eigen = SymmetricEigen::new(a);
            let mut values: Vec<(f64, usize)> = (0..3).map(|i| (eigen.eigenvalues[i], i)).collect();
            values.sort_by(|x, y| x.0.total_cmp(&y.0));
            let (smallest, middle, normal) = smallest_eigen(&a).expect("distinct eigenvalues");
            let scale = values[2].0.abs().max(1e-12);
            assert!(
                (smallest - values[0].0).abs() < 1e-9 * scale,
                "{smallest} vs {values:?}"
            );
            assert!(
                (middle - values[1].0).abs() < 1e-9 * scale,
                "{middle} vs {values:?}"
            );
            let reference = eigen.eigenvectors.column(values[0].1).into_owned();
            assert!(
                normal.dot(&reference).abs() > 1.0 - 1e-6,
                "{normal} vs {reference}"
            );
        }
    }
}
