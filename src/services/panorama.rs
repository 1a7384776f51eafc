use std::time::Duration;

use aeos_bus::{monotonic_ns, Bus, BusError, ServiceCounters, StatusReporter};
use aeos_panorama::{PanoramaBuilder, PanoramaConfig};
use aeos_pipeline::stages::build_panorama;
use aeos_types::{Odometry, Panorama, RegisteredScan, Stage};

use crate::services::error_log::ErrorLog;
use crate::services::stop_or_report;

/// The panorama process: `lio/registered` and `lio/odometry` in, `map/panorama` out, one
/// panorama per odometry message. The registered topic is drained again before each
/// panorama: LIO publishes a scan before its odometry, so the scan is always in the map.
pub fn run(bus: &Bus, config: PanoramaConfig) -> anyhow::Result<()> {
    let registered = bus.subscriber::<RegisteredScan>()?;
    let odometry = bus.subscriber::<Odometry>()?;
    let mut builder = PanoramaBuilder::new(config)?;
    let mut panoramas = bus.publisher::<Panorama>()?;
    let mut errors = ErrorLog::default();
    let waiter = bus.waiter()?;
    let _attached = [waiter.attach(&registered)?, waiter.attach(&odometry)?];
    let mut status = StatusReporter::new(bus, "panorama", Duration::from_secs(1))?;
    tracing::info!("panorama: running");
    let mut failure: Option<BusError> = None;
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        registered.drain(|scan| {
            builder.push_scan(scan);
        })?;
        odometry.clear_wakeups();
        while odometry.receive_one(|pose| {
            if let Err(e) = registered.drain(|scan| {
                builder.push_scan(scan);
            }) {
                failure.get_or_insert(e);
            }
            let seq = panoramas.stats().sent;
            let sent = panoramas.loan_zeroed().and_then(|mut out| {
                match build_panorama(&mut builder, pose, seq, &mut out) {
                    Ok(_) => {
                        out.trace.stamp(Stage::Panorama, monotonic_ns());
                        out.send().map(|_| ())
                    }
                    Err(e) => {
                        errors.report("lio/odometry", &e);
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
        let (r, o, p) = (registered.stats(), odometry.stats(), panoramas.stats());
        let counters = ServiceCounters {
            messages_in: r.received + o.received,
            messages_out: p.sent,
            drops: p.dropped,
            sequence_gaps: r.gaps + o.gaps,
            input_errors: errors.count(),
        };
        if stop_or_report(wake, &mut status, &counters, "panorama", || {
            format!("{} panoramas out", p.sent)
        }) {
            return Ok(());
        }
    }
}
