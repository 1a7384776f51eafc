//! The panorama stage's core: local map in, panoramas out.

use aeos_types::{Panorama, RegisteredScan, RigidTransform};

use crate::binning::{bin_points, write_depth_from_keys, write_nearest_points, EMPTY_KEY};
use crate::simd::Isa;
#[cfg(doc)]
use crate::SphericalPoints;
use crate::{
    estimate_normals, validated, BodyFromWorld, Grid, LocalMap, PanoramaConfig, PanoramaError,
    PixelPoints, PushOutcome,
};

/// What one build used and produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BuildStats {
    /// Points in the local map at build time.
    pub points_in_map: usize,
    /// Points projected (not closer than `min_range_m`).
    pub points_used: usize,
    pub pixels_filled_hi: usize,
    pub pixels_filled_lo: usize,
    pub normals_filled: usize,
}

/// Owns the local map and every scratch buffer; [`build`](Self::build) writes a whole
/// [`Panorama`] in place and allocates nothing.
///
/// A build makes one pass over the local map that bins every point into both grids at once,
/// keeping per pixel a 64-bit key of its nearest point (see `binning`); the high-resolution
/// pixels' points are then recomputed from the winning points' indices. The result equals,
/// bit for bit, [`SphericalPoints`] followed by [`project`](crate::project),
/// [`write_depth`](crate::write_depth), [`PixelPoints::fill_from_nearest`] and
/// [`estimate_normals`].
#[derive(Debug)]
pub struct PanoramaBuilder {
    config: PanoramaConfig,
    local_map: LocalMap,
    isa: Isa,
    keys_hi: Vec<u64>,
    keys_lo: Vec<u64>,
    pixel_points_hi: PixelPoints,
}

impl PanoramaBuilder {
    pub fn new(config: PanoramaConfig) -> Result<Self, PanoramaError> {
        let local_map = LocalMap::new(&config)?;
        Ok(Self {
            isa: Isa::detect(),
            keys_hi: vec![EMPTY_KEY; Grid::HI.pixel_count()],
            keys_lo: vec![EMPTY_KEY; Grid::LO.pixel_count()],
            pixel_points_hi: PixelPoints::new(Grid::HI),
            local_map,
            config,
        })
    }

    pub fn config(&self) -> &PanoramaConfig {
        &self.config
    }

    pub fn local_map(&self) -> &LocalMap {
        &self.local_map
    }

    pub fn push_scan(&mut self, scan: &RegisteredScan) -> PushOutcome {
        self.local_map.push_scan(scan)
    }

    /// Fills `out` (all but its `trace`, which the caller derives from the upstream
    /// message) with the panoramas of the local map seen from `world_from_body` at
    /// `time_ns`. Scans older than the time window before `time_ns` are dropped first.
    pub fn build(
        &mut self,
        world_from_body: &RigidTransform,
        time_ns: u64,
        out: &mut Panorama,
    ) -> Result<BuildStats, PanoramaError> {
        let (position, orientation) = validated(world_from_body)?;
        self.local_map.expire(time_ns);

        let body_from_world = BodyFromWorld::inverse_of(position, orientation);
        let min_range_m = self.config.min_range_m;
        let min_range_sq = min_range_m * min_range_m;
        let (older, newer) = self.local_map.points_in_world();
        // `max_points` is at most MAX_POINTS_MAX, so every index fits the key's low half.
        #[allow(
            clippy::expect_used,
            reason = "the local map holds at most MAX_POINTS_MAX points"
        )]
        let first_newer = u32::try_from(older.len()).expect("local map within MAX_POINTS_MAX");
        self.keys_hi.fill(EMPTY_KEY);
        self.keys_lo.fill(EMPTY_KEY);
        let mut points_used = 0;
        for (points, first_index) in [(older, 0), (newer, first_newer)] {
            points_used += bin_points(
                self.isa,
                points,
                first_index,
                &body_from_world,
                min_range_sq,
                &mut self.keys_hi,
                &mut self.keys_lo,
            );
        }

        // The nearest point of each high-resolution pixel, in the body frame: the same
        // transform of the same world point as in the pass, so the same bits.
        let pixels_filled_hi = write_nearest_points(
            self.isa,
            &self.keys_hi,
            [older, newer],
            &body_from_world,
            &mut self.pixel_points_hi,
            &mut out.depth_hi,
        );
        let normals_filled = estimate_normals(
            &self.pixel_points_hi,
            self.config.normal_max_relative_jump,
            &mut out.normal_hi,
        )?;
        let pixels_filled_lo = write_depth_from_keys(&self.keys_lo, &mut out.depth_lo);

        out.time_ns = time_ns;
        out.body_position = position.to_array();
        out.body_orientation = orientation.to_array();
        let stats = BuildStats {
            points_in_map: self.local_map.point_count(),
            points_used,
            pixels_filled_hi,
            pixels_filled_lo,
            normals_filled,
        };
        tracing::trace!(?stats, time_ns, "panorama built");
        Ok(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use aeos_types::WorldPoint;

    #[test]
    fn build_rejects_a_bad_pose_and_leaves_the_output_alone() {
        let mut builder = PanoramaBuilder::new(PanoramaConfig::default()).expect("valid config");
        let mut out = bytemuck::zeroed_box::<Panorama>();
        out.time_ns = 7;
        let nan = RigidTransform::from_position_xyzw([f64::NAN; 3], [0.0, 0.0, 0.0, 1.0]);
        assert!(matches!(
            builder.build(&nan, 1, &mut out),
            Err(PanoramaError::NonFinitePose { .. })
        ));
        let zero = RigidTransform::from_position_xyzw([0.0; 3], [0.0; 4]);
        assert!(matches!(
            builder.build(&zero, 1, &mut out),
            Err(PanoramaError::DegenerateQuaternion { .. })
        ));
        assert_eq!(out.time_ns, 7);
    }

    /// The fused build equals the documented stages (`SphericalPoints`, `project`,
    /// `write_depth`, `PixelPoints::fill_from_nearest`, `estimate_normals`) bit for bit,
    /// over a local map whose ring has wrapped, with points at and near the body.
    #[test]
    fn build_equals_the_stages_bit_for_bit() {
        use crate::{project, write_depth, Nearest, SphericalPoints};
        let config = PanoramaConfig {
            max_points: 50_000,
            time_window_s: 100.0,
            point_stride: 1,
            ..Default::default()
        };
        let mut builder = PanoramaBuilder::new(config.clone()).expect("valid config");
        let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 40) as f32 / (1u64 << 24) as f32
        };
        let position = glam::DVec3::new(1.0, 2.0, 0.5);
        let orientation = glam::DQuat::from_rotation_z(0.3) * glam::DQuat::from_rotation_x(0.1);
        let mut out = bytemuck::zeroed_box::<Panorama>();
        for k in 0..7u64 {
            scan.time_ns = k * 100_000_000;
            scan.len = 9_000;
            for p in &mut scan.points[..9_000] {
                // A room-like box of 4 m about the body, some points repeated or close.
                let c = [next(), next(), next()].map(|c| 8.0 * c - 4.0);
                let scale = if next() < 0.03 { 0.01 } else { 1.0 };
                *p = WorldPoint {
                    x: position.x as f32 + c[0] * scale,
                    y: position.y as f32 + c[1] * scale,
                    z: position.z as f32 + (c[2] * scale).clamp(-1.5, 2.5),
                    intensity: 0.0,
                };
            }
            builder.push_scan(&scan);
        }
        let (older, newer) = builder.local_map().points_in_world();
        assert!(!newer.is_empty(), "the ring should have wrapped");
        let (older, newer) = (older.to_vec(), newer.to_vec());
        let pose = RigidTransform::new(orientation, position);
        let stats = builder
            .build(&pose, scan.time_ns, &mut out)
            .expect("valid pose");

        let body_from_world = BodyFromWorld::inverse_of(position, orientation.normalize());
        let mut spherical = SphericalPoints::with_capacity(older.len() + newer.len());
        spherical.extend_from_world(&older, &body_from_world, config.min_range_m);
        spherical.extend_from_world(&newer, &body_from_world, config.min_range_m);
        let mut nearest_hi = vec![Nearest::EMPTY; Grid::HI.pixel_count()];
        let mut nearest_lo = vec![Nearest::EMPTY; Grid::LO.pixel_count()];
        let used = project(&spherical, Grid::HI, &mut nearest_hi).expect("sized");
        project(&spherical, Grid::LO, &mut nearest_lo).expect("sized");
        let mut depth_hi = vec![0.0; Grid::HI.pixel_count()];
        let mut depth_lo = vec![0.0; Grid::LO.pixel_count()];
        let filled_hi = write_depth(Grid::HI, &nearest_hi, &mut depth_hi).expect("sized");
        let filled_lo = write_depth(Grid::LO, &nearest_lo, &mut depth_lo).expect("sized");
        let mut pixels = PixelPoints::new(Grid::HI);
        pixels.fill_from_nearest(&nearest_hi).expect("sized");
        let mut normals = vec![[0.0; 3]; Grid::HI.pixel_count()];
        let normals_filled =
            estimate_normals(&pixels, config.normal_max_relative_jump, &mut normals)
                .expect("sized");

        assert!(
            used < older.len() + newer.len(),
            "some points should be skipped"
        );
        assert_eq!(
            (
                stats.points_used,
                stats.pixels_filled_hi,
                stats.pixels_filled_lo
            ),
            (used, filled_hi, filled_lo)
        );
        assert_eq!(stats.normals_filled, normals_filled);
        let bits = |v: &[f32]| v.iter().map(|d| d.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&out.depth_hi), bits(&depth_hi));
        assert_eq!(bits(&out.depth_lo), bits(&depth_lo));
        assert_eq!(
            bits(out.normal_hi.as_flattened()),
            bits(normals.as_flattened())
        );
    }

    #[test]
    fn invalid_config_is_rejected() {
        let config = PanoramaConfig {
            max_points: 0,
            ..Default::default()
        };
        assert!(matches!(
            PanoramaBuilder::new(config),
            Err(PanoramaError::InvalidConfig {
                field: "max_points",
                ..
            })
        ));
    }

    #[test]
    fn one_point_ahead_of_a_yawed_body_lands_in_front() {
        let mut builder = PanoramaBuilder::new(PanoramaConfig::default()).expect("valid config");
        let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
        scan.time_ns = 1_000;
        scan.len = 1;
        // Body at (1, 1, 0) yawed by +90 degrees: its +x axis is the world's +y.
        scan.points[0] = WorldPoint {
            x: 1.0,
            y: 4.0,
            z: 0.0,
            intensity: 0.0,
        };
        builder.push_scan(&scan);
        let yaw = glam::DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2);
        let pose = RigidTransform::new(yaw, glam::DVec3::new(1.0, 1.0, 0.0));
        let mut out = bytemuck::zeroed_box::<Panorama>();
        let stats = builder.build(&pose, 1_000, &mut out).expect("valid pose");
        assert_eq!(stats.points_used, 1);
        assert_eq!((stats.pixels_filled_hi, stats.pixels_filled_lo), (1, 1));
        assert!((out.depth_hi[90 * 360 + 180] - 3.0).abs() < 1e-5);
        assert!((out.depth_lo[20 * 80 + 40] - 3.0).abs() < 1e-5);
        assert_eq!(out.time_ns, 1_000);
        assert_eq!(out.body_position, [1.0, 1.0, 0.0]);
    }

    #[test]
    fn scans_older_than_the_window_before_the_build_time_are_not_used() {
        let mut builder = PanoramaBuilder::new(PanoramaConfig::default()).expect("valid config");
        let mut scan = bytemuck::zeroed_box::<RegisteredScan>();
        scan.len = 1;
        scan.points[0] = WorldPoint {
            x: 3.0,
            y: 0.0,
            z: 0.0,
            intensity: 0.0,
        };
        builder.push_scan(&scan);
        let pose = RigidTransform::from_position_xyzw([0.0; 3], [0.0, 0.0, 0.0, 1.0]);
        let mut out = bytemuck::zeroed_box::<Panorama>();
        let stats = builder
            .build(&pose, 20_000_000_000, &mut out)
            .expect("valid pose");
        assert_eq!((stats.points_in_map, stats.pixels_filled_hi), (0, 0));
    }
}
