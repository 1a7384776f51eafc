//! One call per downstream stage: the stage core, and the message it publishes with its
//! trace derived from the input. The services and the lockstep chain both call these.

use aeos_controller::{Controller, ControllerError, ControllerInputs, StepReport};
use aeos_panorama::{BuildStats, PanoramaBuilder, PanoramaError};
use aeos_types::{MotorCommand, Odometry, Panorama, RigidTransform, Trace, UncertaintyProfile};
use aeos_uncertainty::{PriorInformation, SampleStats, UncertaintyError, UncertaintySampler};

/// The body pose of an odometry message.
pub fn world_from_body(odometry: &Odometry) -> RigidTransform {
    RigidTransform::from_position_xyzw(odometry.position, odometry.orientation)
}

/// `map/panorama` seen from the odometry's pose (the registered scans are pushed before).
pub fn build_panorama(
    builder: &mut PanoramaBuilder,
    odometry: &Odometry,
    seq: u64,
    out: &mut Panorama,
) -> Result<BuildStats, PanoramaError> {
    let stats = builder.build(&world_from_body(odometry), odometry.time_ns, out)?;
    out.trace = Trace::derived(&odometry.trace, seq);
    Ok(stats)
}

/// `control/uncertainty` from a panorama, with the odometry's covariance as prior
/// information when given.
pub fn sample_uncertainty(
    sampler: &mut UncertaintySampler,
    panorama: &Panorama,
    rotor_angle: f64,
    prior_from: Option<&Odometry>,
    seq: u64,
    out: &mut UncertaintyProfile,
) -> Result<SampleStats, UncertaintyError> {
    let prior = prior_from
        .map(PriorInformation::from_odometry)
        .transpose()?;
    let stats = sampler.sample(panorama, rotor_angle, prior.as_ref(), out)?;
    out.trace = Trace::derived(&panorama.trace, seq);
    Ok(stats)
}

/// `control/motor` from the newest inputs; the trace follows the profile when there is one
/// (it carries the whole chain's stamps), else the odometry.
pub fn control(
    controller: &mut Controller,
    odometry: &Odometry,
    profile: Option<&UncertaintyProfile>,
    panorama: Option<&Panorama>,
    rotor_angle: f64,
    seq: u64,
    out: &mut MotorCommand,
) -> Result<StepReport, ControllerError> {
    let time_ns = profile.map_or(odometry.time_ns, |p| p.time_ns);
    let inputs = ControllerInputs {
        odometry,
        profile,
        panorama,
        rotor_angle,
        time_ns,
    };
    let report = controller.step(&inputs, out)?;
    out.trace = Trace::derived(profile.map_or(&odometry.trace, |p| &p.trace), seq);
    out.time_ns = time_ns;
    Ok(report)
}
