//! The information of the views the rotor has just taken, as a prior for the next profile.
//!
//! The odometry registers every scan against a map of its recent views, so what it knows
//! is shaped by the recent views' `Lambda(theta_t)`. Adding their running average to every
//! candidate angle's information makes `U` rate an angle by what it adds: a second look at
//! the wall just seen halves U at best, a view that constrains what the last views left
//! loose lowers it much more. `M <- f M + (1 - f) Lambda(theta_t) / sigma^2` with
//! `f = exp(-dt / tau)` (a view held still gives `M = Lambda`), kept in the world frame
//! (rotation and translation both rotated by `world_from_body`) so that a turning body does
//! not smear it.

use nalgebra::{Matrix6, Rotation3};

/// Exponentially fading sum of the information of the views taken.
#[derive(Debug, Clone, PartialEq)]
pub struct ViewMemory {
    time_constant_s: f64,
    information_in_world: Matrix6<f64>,
    last_time_ns: Option<u64>,
    /// The fading factor of the last `prior_at`, the weight `1 - fade` of the next view.
    fade: f64,
}

impl ViewMemory {
    /// `time_constant_s` > 0: how long a view is remembered (its weight falls by e).
    pub fn new(time_constant_s: f64) -> Self {
        Self {
            time_constant_s,
            information_in_world: Matrix6::zeros(),
            last_time_ns: None,
            fade: 0.0,
        }
    }

    /// The remembered information at `time_ns` on (rotation, body-frame translation), for
    /// the body at `world_from_body`; fades it to `time_ns`. Time going backwards (a replay
    /// restarted) forgets everything.
    pub fn prior_at(&mut self, time_ns: u64, world_from_body: &Rotation3<f64>) -> Matrix6<f64> {
        match self.last_time_ns {
            Some(last) if time_ns >= last => {
                let dt = (time_ns - last) as f64 * 1e-9;
                self.fade = (-dt / self.time_constant_s).exp();
                self.information_in_world *= self.fade;
            }
            Some(_) => {
                self.information_in_world = Matrix6::zeros();
                self.fade = 0.0;
            }
            None => self.fade = 0.0,
        }
        self.last_time_ns = Some(time_ns);
        let change = change_of_frame(world_from_body);
        change.transpose() * self.information_in_world * change
    }

    /// Adds the view taken now: its weighted information on (rotation, body translation).
    pub fn remember(
        &mut self,
        information_in_body: &Matrix6<f64>,
        world_from_body: &Rotation3<f64>,
    ) {
        let change = change_of_frame(world_from_body);
        self.information_in_world +=
            change * information_in_body * change.transpose() * (1.0 - self.fade);
    }

    pub fn information_in_world(&self) -> &Matrix6<f64> {
        &self.information_in_world
    }
}

/// `delta_world = T delta_body` for both the rotation and the translation error.
fn change_of_frame(world_from_body: &Rotation3<f64>) -> Matrix6<f64> {
    let mut change = Matrix6::zeros();
    change
        .fixed_view_mut::<3, 3>(0, 0)
        .copy_from(world_from_body.matrix());
    change
        .fixed_view_mut::<3, 3>(3, 3)
        .copy_from(world_from_body.matrix());
    change
}

#[cfg(test)]
mod tests {
    use super::*;

    fn translation_x(value: f64) -> Matrix6<f64> {
        let mut m = Matrix6::zeros();
        m[(3, 3)] = value;
        m
    }

    #[test]
    fn a_view_fades_by_e_per_time_constant() {
        let mut memory = ViewMemory::new(0.5);
        let identity = Rotation3::identity();
        assert_eq!(memory.prior_at(1_000_000_000, &identity), Matrix6::zeros());
        memory.remember(&translation_x(10.0), &identity);
        let later = memory.prior_at(1_500_000_000, &identity);
        assert!((later[(3, 3)] - 10.0 * (-1.0f64).exp()).abs() < 1e-12);
        let back = memory.prior_at(1_000_000_000, &identity);
        assert_eq!(back, Matrix6::zeros(), "time going backwards forgets");
    }

    #[test]
    fn a_view_stays_put_in_the_world_while_the_body_turns() {
        let mut memory = ViewMemory::new(1.0);
        let facing_x = Rotation3::identity();
        memory.prior_at(0, &facing_x);
        // Constraint along body x while the body faces world x.
        memory.remember(&translation_x(4.0), &facing_x);
        // Yawed 90 deg: world x is now body -y.
        let yawed = Rotation3::from_euler_angles(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        let prior = memory.prior_at(0, &yawed);
        assert!(prior[(3, 3)].abs() < 1e-12);
        assert!((prior[(4, 4)] - 4.0).abs() < 1e-12);
    }
}
