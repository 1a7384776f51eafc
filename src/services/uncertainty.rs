use std::time::Duration;

use aeos_bus::{monotonic_ns, Bus, BusError, ServiceCounters, StatusReporter};
use aeos_pipeline::stages::sample_uncertainty;
use aeos_types::{Encoder, Panorama, Stage, UncertaintyProfile};
use aeos_uncertainty::{SensorFov, UncertaintyConfig, UncertaintySampler};

use crate::services::error_log::ErrorLog;
use crate::services::stop_or_report;

/// The uncertainty process: `map/panorama` in, `control/uncertainty` out, with the profile
/// starting at the newest encoder angle.
pub fn run(bus: &Bus, config: UncertaintyConfig, fov: SensorFov) -> anyhow::Result<()> {
    let panoramas = bus.subscriber::<Panorama>()?;
    let encoder = bus.subscriber::<Encoder>()?;
    let mut sampler = UncertaintySampler::new(fov, config)?;
    let mut profiles = bus.publisher::<UncertaintyProfile>()?;
    let mut errors = ErrorLog::default();
    let mut rotor_angle = 0.0;
    let waiter = bus.waiter()?;
    let _attached = [waiter.attach(&panoramas)?];
    let mut status = StatusReporter::new(bus, "uncertainty", Duration::from_secs(1))?;
    tracing::info!("uncertainty: running");
    let mut failure: Option<BusError> = None;
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        encoder.drain(|sample| rotor_angle = sample.angle)?;
        panoramas.clear_wakeups();
        while panoramas.receive_one(|panorama| {
            let seq = profiles.stats().sent;
            let sent = profiles.loan_zeroed().and_then(|mut out| {
                match sample_uncertainty(&mut sampler, panorama, rotor_angle, None, seq, &mut out) {
                    Ok(_) => {
                        out.trace.stamp(Stage::Uncertainty, monotonic_ns());
                        out.send().map(|_| ())
                    }
                    Err(e) => {
                        errors.report("map/panorama", &e);
                        Ok(())
                    }
                }
            });
            if let Err(e) = sent {
                failure.get_or_insert(e);
            }
        })? {
            if let Some(e) = failure.take() {
                return Err(e.into());
            }
        }
        let (i, o) = (panoramas.stats(), profiles.stats());
        let counters = ServiceCounters {
            messages_in: i.received,
            messages_out: o.sent,
            drops: o.dropped,
            sequence_gaps: i.gaps,
            input_errors: errors.count(),
        };
        if stop_or_report(wake, &mut status, &counters, "uncertainty", || {
            format!("{} profiles out", o.sent)
        }) {
            return Ok(());
        }
    }
}
