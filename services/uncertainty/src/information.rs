//! The point-to-plane information `J J^T` of one constraint, packed as the 21 entries of
//! its upper triangle plus a count of constraints.
//!
//! `J = [ p x n ; n ]` is the Jacobian of the residual `n . (R p + t)` with respect to a
//! rotation error (on the right) and a translation. The panorama gives `p` and `n` in the
//! body frame, which makes the translation block body-frame too; the odometry's translation
//! error is in the world frame, `J_world = diag(I, R_world_from_body) J_body`. That change
//! of frame is orthogonal, so `tr(Lambda^-1)` is the same in both (only a prior must be
//! brought into the body frame, see `prior`).
//!
//! The order of the channels ([`PACKED_INDEX`]) is the one four-lane products make with
//! the fewest shuffles: with `m = p x n`, lanes `m_i [n_x n_y n_z m_x]` for each `i`,
//! then `n_x [n_x n_y n_z]` and the count, `[n_y n_y n_z m_y] [n_y n_z n_z m_y]`, and
//! `[m_y m_z] [m_z m_z]`. Each channel is its own sum, so the order changes no value.

use glam::DVec3;
use nalgebra::Matrix6;

/// Entries of a symmetric 6x6 matrix's upper triangle.
pub const PACKED_ENTRIES: usize = 21;
/// Packed entries plus the constraint count.
pub const CHANNELS: usize = PACKED_ENTRIES + 1;
/// Index of the constraint count in a packed accumulator.
pub const COUNT: usize = 15;

/// `(row, column)` of `J J^T` that each channel holds (`J = [m; n]`: rows 0-2 are `m`,
/// 3-5 are `n`); `None` for the count.
const PACKED_INDEX: [Option<(usize, usize)>; CHANNELS] = [
    Some((0, 3)),
    Some((0, 4)),
    Some((0, 5)),
    Some((0, 0)),
    Some((1, 3)),
    Some((1, 4)),
    Some((1, 5)),
    Some((0, 1)),
    Some((2, 3)),
    Some((2, 4)),
    Some((2, 5)),
    Some((0, 2)),
    Some((3, 3)),
    Some((3, 4)),
    Some((3, 5)),
    None,
    Some((4, 4)),
    Some((4, 5)),
    Some((5, 5)),
    Some((1, 1)),
    Some((1, 2)),
    Some((2, 2)),
];

/// `J = [ p x n ; n ]` for a point and its unit normal in the body frame.
#[inline]
pub fn point_to_plane_jacobian(point_in_body: DVec3, normal_in_body: DVec3) -> [f64; 6] {
    let moment = point_in_body.cross(normal_in_body);
    [
        moment.x,
        moment.y,
        moment.z,
        normal_in_body.x,
        normal_in_body.y,
        normal_in_body.z,
    ]
}

/// Adds `J J^T` and one to the count.
#[inline(always)]
pub fn add_outer_product(jacobian: &[f64; 6], packed: &mut [f64; CHANNELS]) {
    // Spelled out in `PACKED_INDEX` order: a loop over the index table is not unrolled and
    // costs half the prefix-sum build. The products are those of the AVX2 fill's lanes
    // (`prefix::Running::add_constraint`), operand for operand.
    let [a, b, c, d, e, f] = *jacobian;
    #[rustfmt::skip]
    let products: [f64; CHANNELS] = [
        a * d, a * e, a * f, a * a,
        b * d, b * e, b * f, b * a,
        c * d, c * e, c * f, c * a,
        d * d, d * e, d * f, 1.0,
        e * e, e * f, f * f, b * b,
        b * c, c * c,
    ];
    for k in 0..CHANNELS {
        packed[k] += products[k];
    }
}

/// Adds `weight d d^T` to the translation block, not to the count: the information of an
/// assumed surface facing the sensor along unit direction `d`.
#[inline(always)]
pub fn add_translation_information(d: DVec3, weight: f64, packed: &mut [f64; CHANNELS]) {
    let w = d * weight;
    packed[12] += w.x * d.x;
    packed[13] += w.x * d.y;
    packed[14] += w.x * d.z;
    packed[16] += w.y * d.y;
    packed[17] += w.y * d.z;
    packed[18] += w.z * d.z;
}

/// The symmetric matrix of a packed accumulator (the count is dropped).
pub fn unpack(packed: &[f64; CHANNELS]) -> Matrix6<f64> {
    let mut matrix = Matrix6::zeros();
    for (k, entry) in PACKED_INDEX.iter().enumerate() {
        if let Some((i, j)) = *entry {
            matrix[(i, j)] = packed[k];
            matrix[(j, i)] = packed[k];
        }
    }
    matrix
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector6;

    #[test]
    fn spelled_out_products_follow_the_index_table() {
        let jacobian = [2.0, 3.0, 5.0, 7.0, 11.0, 13.0];
        let mut packed = [0.0; CHANNELS];
        add_outer_product(&jacobian, &mut packed);
        let mut seen = [[false; 6]; 6];
        for (k, entry) in PACKED_INDEX.iter().enumerate() {
            match *entry {
                Some((i, j)) => {
                    assert!(i <= j && !seen[i][j], "entry {k} ({i}, {j}) twice or below");
                    seen[i][j] = true;
                    assert_eq!(packed[k], jacobian[i] * jacobian[j], "entry {k} ({i}, {j})");
                }
                None => assert_eq!(k, COUNT),
            }
        }
        assert_eq!(packed[COUNT], 1.0);
        assert_eq!(
            seen.iter().flatten().filter(|&&s| s).count(),
            PACKED_ENTRIES
        );
    }

    #[test]
    fn packed_outer_product_unpacks_to_j_j_transpose() {
        let p = DVec3::new(1.0, -2.0, 3.5);
        let n = DVec3::new(0.2, 0.3, -0.9).normalize();
        let jacobian = point_to_plane_jacobian(p, n);
        let mut packed = [0.0; CHANNELS];
        add_outer_product(&jacobian, &mut packed);
        add_outer_product(&jacobian, &mut packed);
        let j = Vector6::from_column_slice(&jacobian);
        assert!((unpack(&packed) - 2.0 * j * j.transpose()).norm() < 1e-12);
        assert_eq!(packed[COUNT], 2.0);
    }

    #[test]
    fn translation_information_is_the_facing_surface_outer_product() {
        let d = DVec3::new(0.3, -0.5, 0.8).normalize();
        let mut packed = [0.0; CHANNELS];
        add_translation_information(d, 0.25, &mut packed);
        let mut facing = [0.0; CHANNELS];
        add_outer_product(&point_to_plane_jacobian(d * 4.0, -d), &mut facing);
        let expected = unpack(&facing) * 0.25;
        assert!((unpack(&packed) - expected).norm() < 1e-12);
        assert_eq!(packed[COUNT], 0.0);
    }

    #[test]
    fn jacobian_is_the_residual_derivative() {
        // r(phi, t) = n . (Exp(phi) p + t); finite differences at zero.
        let p = DVec3::new(2.0, 1.0, -0.5);
        let n = DVec3::new(0.3, -0.4, 0.5).normalize();
        let jacobian = point_to_plane_jacobian(p, n);
        let h = 1e-6;
        let axes = [DVec3::X, DVec3::Y, DVec3::Z];
        for (k, axis) in axes.iter().enumerate() {
            let rotated = glam::DQuat::from_scaled_axis(*axis * h) * p;
            let d_rotation = (n.dot(rotated) - n.dot(p)) / h;
            assert!((d_rotation - jacobian[k]).abs() < 1e-5, "rotation {k}");
            let d_translation = (n.dot(p + *axis * h) - n.dot(p)) / h;
            assert!(
                (d_translation - jacobian[3 + k]).abs() < 1e-5,
                "translation {k}"
            );
        }
    }
}
