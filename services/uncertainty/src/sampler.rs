//! `U(theta_s)` for all candidate rotor angles from one panorama, by prefix sums.
//!
//! Per message, for each row the sensor can see: build the row's cyclic prefix sum of the
//! packed `J J^T`, then add to every candidate angle's `Lambda` one or two prefix
//! differences per seen column run (the mask at angle 0 shifted by the angle, rounded to
//! the nearest column: exact at whole degrees, at most half a column off otherwise; the
//! default 5 deg step is five columns). Last, a 6x6 Cholesky per angle for `tr(A^-1)`.

use aeos_types::{Panorama, UncertaintyProfile, UNCERTAINTY_MAX_SAMPLES};
use nalgebra::Matrix6;
use tracing::{debug, warn};

use crate::config::UncertaintyConfig;
use crate::coverage::{Unexplored, ViewCoverage};
use crate::error::UncertaintyError;
use crate::fov::SensorFov;
use crate::grid::{shift_in_columns, wrap_angle, PixelDirections};
use crate::information::{unpack, CHANNELS, COUNT};
use crate::inverse_trace::trace_of_inverse;
use crate::mask::SeenMask;
use crate::pixel::PixelCounts;
use crate::prefix::{RowInputs, RowPrefixSum};
use crate::prior::{rotation_of, PriorInformation};
use crate::reference;
use crate::smoothing::SmoothedNormals;
use crate::view_memory::ViewMemory;

/// What one [`UncertaintySampler::sample`] call found.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SampleStats {
    /// Pixels of the rows the sensor can see at some angle, by class.
    pub pixels: PixelCounts,
    /// Samples written.
    pub len: u32,
    /// Fewest and most constraints (used pixels) seen at one sample angle.
    pub fewest_constraints: u32,
    pub most_constraints: u32,
    /// Sample angles that see no constraint at all: U there is the regularisation's (and
    /// prior's) alone, `6 / regularisation` without a prior.
    pub angles_without_constraints: u32,
    /// Sample angles whose Cholesky failed; U there is the bound `tr((eps I + prior)^-1)`.
    pub factorisation_failures: u32,
}

impl SampleStats {
    /// No sample angle saw anything: the profile is the regularisation alone.
    pub fn regularisation_only(&self) -> bool {
        self.len > 0 && self.angles_without_constraints == self.len
    }
}

/// Samples `U(theta)` over rotor angles for one sensor; owns all scratch memory.
#[derive(Debug, Clone)]
pub struct UncertaintySampler {
    fov: SensorFov,
    config: UncertaintyConfig,
    directions: PixelDirections,
    mask: SeenMask,
    prefix: RowPrefixSum,
    /// Column shift of each sample of the current call.
    shifts: Vec<usize>,
    /// Packed unweighted `Lambda` of each sample of the last call.
    information: Vec<[f64; CHANNELS]>,
    /// The views taken, when `view_memory_s` > 0.
    memory: Option<ViewMemory>,
    /// Which pixels were looked at lately, when `unexplored_weight` > 0.
    coverage: Option<ViewCoverage>,
    normals: SmoothedNormals,
}

impl UncertaintySampler {
    pub fn new(fov: SensorFov, config: UncertaintyConfig) -> Result<Self, UncertaintyError> {
        config.validate()?;
        let directions = PixelDirections::new();
        let mask = SeenMask::at_zero(&fov, &directions);
        debug!(
            rows = mask.row_count(),
            seen_pixels = mask.seen_pixels(),
            "uncertainty sampler: field of view mask"
        );
        Ok(Self {
            fov,
            config,
            prefix: RowPrefixSum::new(),
            shifts: Vec::with_capacity(UNCERTAINTY_MAX_SAMPLES),
            information: vec![[0.0; CHANNELS]; UNCERTAINTY_MAX_SAMPLES],
            memory: (config.view_memory_s > 0.0).then(|| ViewMemory::new(config.view_memory_s)),
            coverage: (config.unexplored_weight > 0.0).then(ViewCoverage::new),
            normals: SmoothedNormals::new(config.normal_smoothing_px as usize),
            directions,
            mask,
        })
    }

    pub fn fov(&self) -> &SensorFov {
        &self.fov
    }

    pub fn config(&self) -> &UncertaintyConfig {
        &self.config
    }

    pub fn mask(&self) -> &SeenMask {
        &self.mask
    }

    /// Writes `U(theta_0 + s delta_theta)`, `s < samples`, into `profile` (values past `len`
    /// are zeroed), with `theta_0 = rotor_angle` wrapped to `[0, 2 pi)`. Copies the
    /// panorama's trace and time; the caller stamps its stage.
    pub fn sample(
        &mut self,
        panorama: &Panorama,
        rotor_angle: f64,
        prior: Option<&PriorInformation>,
        profile: &mut UncertaintyProfile,
    ) -> Result<SampleStats, UncertaintyError> {
        if !rotor_angle.is_finite() {
            return Err(UncertaintyError::NonFiniteRotorAngle(rotor_angle));
        }
        let theta0 = wrap_angle(rotor_angle);
        let len = self.config.samples as usize;
        self.shifts.clear();
        self.shifts.extend(
            (0..len).map(|s| shift_in_columns(theta0 + s as f64 * self.config.delta_theta)),
        );
        for packed in &mut self.information[..len] {
            *packed = [0.0; CHANNELS];
        }
        if let Some(coverage) = &mut self.coverage {
            coverage.mark(&self.mask, theta0, panorama.time_ns);
        }
        let stale_before_ns = panorama
            .time_ns
            .saturating_sub((self.config.unexplored_after_s * 1e9) as u64);
        self.normals.start();
        let mut pixels = PixelCounts::default();
        for (v, runs) in self.mask.rows() {
            let unexplored = self.coverage.as_ref().map(|coverage| Unexplored {
                last_viewed_ns: coverage.row(v),
                stale_before_ns,
                weight: self.config.unexplored_weight,
            });
            let row = RowInputs {
                panorama,
                v,
                normals: self.normals.row(panorama, v),
                directions: &self.directions,
                fov: &self.fov,
                unexplored,
            };
            self.prefix.fill(row, &mut pixels);
            for (packed, &shift) in self.information.iter_mut().zip(&self.shifts) {
                for &run in runs {
                    self.prefix.add_run(run, shift, packed);
                }
            }
        }

        let weight = 1.0 / (self.config.residual_sigma * self.config.residual_sigma);
        let mut base = Matrix6::identity() * self.config.regularisation;
        if let Some(prior) = prior {
            base += prior.information_in_body();
        }
        let world_from_body = match self.memory {
            Some(_) => Some(rotation_of(&panorama.body_orientation).ok_or(
                UncertaintyError::InvalidPanoramaPose("body orientation is not a unit quaternion"),
            )?),
            None => None,
        };
        if let (Some(memory), Some(rotation)) = (&mut self.memory, &world_from_body) {
            base += memory.prior_at(panorama.time_ns, rotation);
        }
        let bound = trace_of_inverse(&base).unwrap_or(6.0 / self.config.regularisation);

        let mut stats = SampleStats {
            pixels,
            len: len as u32,
            fewest_constraints: u32::MAX,
            ..SampleStats::default()
        };
        for (s, packed) in self.information[..len].iter().enumerate() {
            let constraints = packed[COUNT].round() as u32;
            stats.fewest_constraints = stats.fewest_constraints.min(constraints);
            stats.most_constraints = stats.most_constraints.max(constraints);
            if constraints == 0 {
                stats.angles_without_constraints += 1;
            }
            let total = unpack(packed) * weight + base;
            profile.values[s] = match trace_of_inverse(&total) {
                Some(u) => u,
                None => {
                    stats.factorisation_failures += 1;
                    bound
                }
            };
        }
        profile.values[len..].fill(0.0);
        if let (Some(memory), Some(rotation)) = (&mut self.memory, &world_from_body) {
            // Sample 0 is the angle the rotor is at: the view being taken.
            memory.remember(&(unpack(&self.information[0]) * weight), rotation);
        }
        profile.trace = panorama.trace;
        profile.time_ns = panorama.time_ns;
        profile.theta0 = theta0;
        profile.delta_theta = self.config.delta_theta;
        profile.len = len as u32;

        if stats.factorisation_failures > 0 {
            warn!(
                failures = stats.factorisation_failures,
                "uncertainty: information not positive definite at some angles; used the prior bound"
            );
        }
        debug!(?stats, "uncertainty profile");
        Ok(stats)
    }

    /// Which pixels were looked at lately, when `unexplored_weight` > 0.
    pub fn coverage(&self) -> Option<&ViewCoverage> {
        self.coverage.as_ref()
    }

    /// The remembered views' information, when `view_memory_s` > 0.
    pub fn view_memory(&self) -> Option<&ViewMemory> {
        self.memory.as_ref()
    }

    /// The unweighted `Lambda` the last [`sample`](Self::sample) found at sample `s`.
    pub fn information_at(&self, s: usize) -> Option<Matrix6<f64>> {
        (s < self.config.samples as usize).then(|| unpack(&self.information[s]))
    }

    /// The unweighted `Lambda(theta)` by brute force over all pixels (exact per-pixel field
    /// of view test at `theta`, no rounding): the reference for [`sample`](Self::sample).
    pub fn lambda_at(&self, panorama: &Panorama, theta: f64) -> Matrix6<f64> {
        reference::lambda_at(&self.fov, &self.directions, panorama, theta).0
    }
}
