//! The panorama stage's core: local map in, panoramas out.

use aeos_types::{Panorama, RegisteredScan};

use crate::{
    estimate_normals, project, write_depth, BodyFromWorld, Grid, LocalMap, Nearest, PanoramaConfig,
    PanoramaError, PixelPoints, PushOutcome, SphericalPoints, WorldFromBody,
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
#[derive(Debug)]
pub struct PanoramaBuilder {
    config: PanoramaConfig,
    local_map: LocalMap,
    spherical: SphericalPoints,
    nearest_hi: Vec<Nearest>,
    nearest_lo: Vec<Nearest>,
    pixel_points_hi: PixelPoints,
}

impl PanoramaBuilder {
    pub fn new(config: PanoramaConfig) -> Result<Self, PanoramaError> {
        let local_map = LocalMap::new(&config)?;
        Ok(Self {
            spherical: SphericalPoints::with_capacity(config.max_points),
            nearest_hi: vec![Nearest::EMPTY; Grid::HI.pixel_count()],
            nearest_lo: vec![Nearest::EMPTY; Grid::LO.pixel_count()],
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
        world_from_body: &WorldFromBody,
        time_ns: u64,
        out: &mut Panorama,
    ) -> Result<BuildStats, PanoramaError> {
        let (position, orientation) = world_from_body.validated()?;
        self.local_map.expire(time_ns);

        let body_from_world = BodyFromWorld::inverse_of(position, orientation);
        let min_range_m = self.config.min_range_m;
        self.spherical.clear();
        let (older, newer) = self.local_map.points_in_world();
        self.spherical
            .extend_from_world(older, &body_from_world, min_range_m);
        self.spherical
            .extend_from_world(newer, &body_from_world, min_range_m);

        let points_used = project(&self.spherical, Grid::HI, &mut self.nearest_hi)?;
        let pixels_filled_hi = write_depth(Grid::HI, &self.nearest_hi, &mut out.depth_hi)?;
        self.pixel_points_hi.fill_from_nearest(&self.nearest_hi)?;
        let normals_filled = estimate_normals(
            &self.pixel_points_hi,
            self.config.normal_max_relative_jump,
            &mut out.normal_hi,
        )?;

        project(&self.spherical, Grid::LO, &mut self.nearest_lo)?;
        let pixels_filled_lo = write_depth(Grid::LO, &self.nearest_lo, &mut out.depth_lo)?;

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
        let nan = WorldFromBody {
            position: [f64::NAN; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
        };
        assert!(matches!(
            builder.build(&nan, 1, &mut out),
            Err(PanoramaError::NonFinitePose { .. })
        ));
        let zero = WorldFromBody {
            position: [0.0; 3],
            orientation: [0.0; 4],
        };
        assert!(matches!(
            builder.build(&zero, 1, &mut out),
            Err(PanoramaError::DegenerateQuaternion { .. })
        ));
        assert_eq!(out.time_ns, 7);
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
        let pose = WorldFromBody::new(glam::DVec3::new(1.0, 1.0, 0.0), yaw);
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
        let pose = WorldFromBody {
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
        };
        let mut out = bytemuck::zeroed_box::<Panorama>();
        let stats = builder
            .build(&pose, 2_000_000_000, &mut out)
            .expect("valid pose");
        assert_eq!((stats.points_in_map, stats.pixels_filled_hi), (0, 0));
    }
}
