//! IMU propagation of the navigation state and of its error-state covariance.
//!
//! The error state is (rotation, position, velocity, gyro bias, accelerometer bias), 15
//! dimensions, the rotation error on the right (body frame): `R = R_hat * Exp(dtheta)`.
//! Gravity is known, (0, 0, -9.80665) m/s^2 in the world frame (z up). Consecutive samples
//! are integrated with their mean (midpoint rule).

use aeos_types::Imu;
use nalgebra::{Matrix3, SMatrix, UnitQuaternion, Vector3};

/// Standard gravity in the world frame (z up).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.80665);

pub type Covariance = SMatrix<f64, 15, 15>;

/// Offsets of the error-state blocks.
pub mod block {
    pub const ROTATION: usize = 0;
    pub const POSITION: usize = 3;
    pub const VELOCITY: usize = 6;
    pub const GYRO_BIAS: usize = 9;
    pub const ACCEL_BIAS: usize = 12;
}

/// The navigation state: `world_from_body`, world velocity and the IMU biases.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NavState {
    pub rotation: UnitQuaternion<f64>,
    pub position: Vector3<f64>,
    pub velocity: Vector3<f64>,
    pub gyro_bias: Vector3<f64>,
    pub accel_bias: Vector3<f64>,
}

impl NavState {
    pub fn is_finite(&self) -> bool {
        self.rotation.coords.iter().all(|v| v.is_finite())
            && self.position.iter().all(|v| v.is_finite())
            && self.velocity.iter().all(|v| v.is_finite())
            && self.gyro_bias.iter().all(|v| v.is_finite())
            && self.accel_bias.iter().all(|v| v.is_finite())
    }
}

/// IMU noise densities used for the process noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImuNoiseDensity {
    /// rad/s/sqrt(Hz)
    pub gyro: f64,
    /// m/s^2/sqrt(Hz)
    pub accel: f64,
    /// rad/s^2/sqrt(Hz)
    pub gyro_bias_walk: f64,
    /// m/s^3/sqrt(Hz)
    pub accel_bias_walk: f64,
}

impl Default for ImuNoiseDensity {
    /// Mid-360-class values (ICM-40609 white noise, estimated bias walks), inflated 10x as
    /// filters usually do to cover vibration and model error.
    fn default() -> Self {
        Self {
            gyro: 7.85e-4,
            accel: 9.81e-3,
            gyro_bias_walk: 2e-4,
            accel_bias_walk: 3e-3,
        }
    }
}

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PropagationError {
    #[error("imu: sample at {got_ns} ns is not after the previous one at {previous_ns} ns")]
    OutOfOrder { previous_ns: u64, got_ns: u64 },
    #[error("imu: {gap_ms:.1} ms between samples at {from_ns} and {to_ns} ns (more than {max_ms:.1} ms): the state was not propagated across the gap")]
    Gap {
        from_ns: u64,
        to_ns: u64,
        gap_ms: f64,
        max_ms: f64,
    },
    #[error("imu: sample at {time_ns} ns has a non-finite {field}")]
    NonFinite { time_ns: u64, field: &'static str },
}

/// Propagates a [`NavState`] and its covariance through IMU samples.
#[derive(Debug, Clone)]
pub struct Propagator {
    pub state: NavState,
    pub covariance: Covariance,
    noise: ImuNoiseDensity,
    max_gap_ns: u64,
    last: Option<(u64, Vector3<f64>, Vector3<f64>)>,
    time_ns: u64,
}

impl Propagator {
    /// Starts at `state` at `time_ns`; samples more than `max_gap_ns` apart are not
    /// integrated across (the state holds and the gap is reported).
    pub fn new(
        state: NavState,
        covariance: Covariance,
        time_ns: u64,
        noise: ImuNoiseDensity,
        max_gap_ns: u64,
    ) -> Self {
        Self {
            state,
            covariance,
            noise,
            max_gap_ns,
            last: None,
            time_ns,
        }
    }

    /// Time of the state.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Integrates from the previous sample to this one. A rejected sample changes nothing;
    /// after a gap the sample becomes the new starting point.
    pub fn propagate(&mut self, imu: &Imu) -> Result<(), PropagationError> {
        let accel = Vector3::from(imu.accel);
        let gyro = Vector3::from(imu.gyro);
        if !accel.iter().all(|v| v.is_finite()) {
            return Err(PropagationError::NonFinite {
                time_ns: imu.time_ns,
                field: "accel",
            });
        }
        if !gyro.iter().all(|v| v.is_finite()) {
            return Err(PropagationError::NonFinite {
                time_ns: imu.time_ns,
                field: "gyro",
            });
        }
        let Some((previous_ns, previous_accel, previous_gyro)) = self.last else {
            self.last = Some((imu.time_ns, accel, gyro));
            self.time_ns = self.time_ns.max(imu.time_ns);
            return Ok(());
        };
        if imu.time_ns <= previous_ns {
            return Err(PropagationError::OutOfOrder {
                previous_ns,
                got_ns: imu.time_ns,
            });
        }
        let dt_ns = imu.time_ns - previous_ns;
        if dt_ns > self.max_gap_ns {
            self.last = Some((imu.time_ns, accel, gyro));
            self.time_ns = imu.time_ns;
            return Err(PropagationError::Gap {
                from_ns: previous_ns,
                to_ns: imu.time_ns,
                gap_ms: dt_ns as f64 * 1e-6,
                max_ms: self.max_gap_ns as f64 * 1e-6,
            });
        }
        // The state may already be ahead of the previous sample (predicted to a scan's end).
        let from_ns = previous_ns.max(self.time_ns);
        if imu.time_ns <= from_ns {
            self.last = Some((imu.time_ns, accel, gyro));
            return Ok(());
        }
        let dt = (imu.time_ns - from_ns) as f64 * 1e-9;
        let omega = (previous_gyro + gyro) * 0.5 - self.state.gyro_bias;
        let specific_force = (previous_accel + accel) * 0.5 - self.state.accel_bias;
        self.integrate(omega, specific_force, dt);
        self.last = Some((imu.time_ns, accel, gyro));
        self.time_ns = imu.time_ns;
        Ok(())
    }

    /// Moves the state forward to `time_ns` with the last sample held (a scan that ends
    /// between two IMU samples). Does nothing for a time not after the state's.
    pub fn predict_to(&mut self, time_ns: u64) {
        let Some((last_ns, accel, gyro)) = self.last else {
            return;
        };
        if time_ns <= self.time_ns || time_ns <= last_ns {
            return;
        }
        let dt = (time_ns - self.time_ns.max(last_ns)) as f64 * 1e-9;
        let omega = gyro - self.state.gyro_bias;
        let specific_force = accel - self.state.accel_bias;
        self.integrate(omega, specific_force, dt);
        self.time_ns = time_ns;
    }

    fn integrate(&mut self, omega: Vector3<f64>, specific_force: Vector3<f64>, dt: f64) {
        let s = &mut self.state;
        let rotation_mid = s.rotation * UnitQuaternion::from_scaled_axis(omega * (0.5 * dt));
        let acceleration = rotation_mid * specific_force + GRAVITY;
        let rotation_matrix = s.rotation.to_rotation_matrix().into_inner();
        s.position += s.velocity * dt + acceleration * (0.5 * dt * dt);
        s.velocity += acceleration * dt;
        s.rotation *= UnitQuaternion::from_scaled_axis(omega * dt);

        let mut f = Covariance::identity();
        let delta_rotation = UnitQuaternion::from_scaled_axis(-omega * dt)
            .to_rotation_matrix()
            .into_inner();
        f.fixed_view_mut::<3, 3>(block::ROTATION, block::ROTATION)
            .copy_from(&delta_rotation);
        f.fixed_view_mut::<3, 3>(block::ROTATION, block::GYRO_BIAS)
            .copy_from(&(-Matrix3::identity() * dt));
        f.fixed_view_mut::<3, 3>(block::POSITION, block::VELOCITY)
            .copy_from(&(Matrix3::identity() * dt));
        f.fixed_view_mut::<3, 3>(block::VELOCITY, block::ROTATION)
            .copy_from(&(-rotation_matrix * skew(&specific_force) * dt));
        f.fixed_view_mut::<3, 3>(block::VELOCITY, block::ACCEL_BIAS)
            .copy_from(&(-rotation_matrix * dt));

        let n = &self.noise;
        let mut q = Covariance::zeros();
        for (offset, density) in [
            (block::ROTATION, n.gyro),
            (block::VELOCITY, n.accel),
            (block::GYRO_BIAS, n.gyro_bias_walk),
            (block::ACCEL_BIAS, n.accel_bias_walk),
        ] {
            for i in 0..3 {
                q[(offset + i, offset + i)] = density * density * dt;
            }
        }
        self.covariance = f * self.covariance * f.transpose() + q;
        self.covariance = (self.covariance + self.covariance.transpose()) * 0.5;
    }
}

/// The cross-product matrix: `skew(a) * b == a.cross(&b)`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}
