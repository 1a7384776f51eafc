use std::time::Duration;

use aeos_bus::{monotonic_ns, Bus, ServiceCounters, StatusReporter};
use aeos_controller::{Controller, ControllerConfig};
use aeos_pipeline::stages::control;
use aeos_types::{Encoder, MotorCommand, Odometry, Panorama, Stage, UncertaintyProfile};

use crate::services::error_log::ErrorLog;
use crate::services::stop_or_report;

/// The controller process: one `control/motor` command per uncertainty profile, from the
/// newest odometry, panorama (its network input) and encoder angle.
pub fn run(bus: &Bus, config: ControllerConfig) -> anyhow::Result<()> {
    let profiles = bus.subscriber::<UncertaintyProfile>()?;
    let odometry_in = bus.subscriber::<Odometry>()?;
    let panoramas = bus.subscriber::<Panorama>()?;
    let encoder = bus.subscriber::<Encoder>()?;
    let mut controller = Controller::from_config(config)?;
    let mut commands = bus.publisher::<MotorCommand>()?;
    let mut errors = ErrorLog::default();
    let mut odometry: Option<Box<Odometry>> = None;
    // Only what the network reads is kept of each panorama: a whole one is a megabyte.
    let mut panorama: Box<Panorama> = bytemuck::zeroed_box();
    let mut have_panorama = false;
    let mut rotor_angle = 0.0;
    let waiter = bus.waiter()?;
    let _attached = [waiter.attach(&profiles)?];
    let mut status = StatusReporter::new(bus, "controller", Duration::from_secs(1))?;
    tracing::info!(policy = %controller.config().policy, "controller: running");
    let mut failure = None;
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        profiles.clear_wakeups();
        loop {
            encoder.drain(|sample| rotor_angle = sample.angle)?;
            odometry_in.drain(|o| match &mut odometry {
                Some(kept) => **kept = *o,
                None => odometry = Some(Box::new(*o)),
            })?;
            panoramas.drain(|p| {
                panorama.trace = p.trace;
                panorama.time_ns = p.time_ns;
                panorama.body_position = p.body_position;
                panorama.body_orientation = p.body_orientation;
                panorama.depth_lo = p.depth_lo;
                have_panorama = true;
            })?;
            let got = profiles.receive_one(|profile| {
                let Some(odometry) = odometry.as_deref() else {
                    errors.report("control/uncertainty", &"no odometry yet");
                    return;
                };
                let seq = commands.stats().sent;
                let sent = commands.loan_zeroed().and_then(|mut out| {
                    let panorama = have_panorama.then_some(&*panorama);
                    match control(
                        &mut controller,
                        odometry,
                        Some(profile),
                        panorama,
                        rotor_angle,
                        seq,
                        &mut out,
                    ) {
                        Ok(_) => {
                            out.trace.stamp(Stage::Controller, monotonic_ns());
                            out.send().map(|_| ())
                        }
                        Err(e) => {
                            errors.report("control/uncertainty", &e);
                            Ok(())
                        }
                    }
                });
                if let Err(e) = sent {
                    failure.get_or_insert(e);
                }
            })?;
            if let Some(e) = failure.take() {
                return Err(anyhow::Error::from(e));
            }
            if !got {
                break;
            }
        }
        let (p, c) = (profiles.stats(), commands.stats());
        let counters = ServiceCounters {
            messages_in: p.received + odometry_in.stats().received + panoramas.stats().received,
            messages_out: c.sent,
            drops: c.dropped,
            sequence_gaps: p.gaps,
            input_errors: errors.count(),
        };
        if stop_or_report(wake, &mut status, &counters, "controller", || {
            format!("{} commands out", c.sent)
        }) {
            return Ok(());
        }
    }
}
