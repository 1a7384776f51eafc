use std::time::Duration;

use aeos_bus::{
    monotonic_ns, Bus, BusError, Publisher, ServiceCounters, StatusReporter, Subscriber,
};
use aeos_lio::odometry::{Lio, LioConfig};
use aeos_lio::wire::{write_odometry, write_registered};
use aeos_types::{Imu, LidarScan, Odometry, RegisteredScan, Stage, Trace};

use crate::services::error_log::ErrorLog;
use crate::services::stop_or_report;

/// The LIO process: `imu` and `lidar/scan` in, `lio/odometry` and `lio/registered` out.
///
/// Before each scan is processed the IMU topic is drained again: ingest publishes a scan's
/// IMU samples before the scan, so the odometry sees them in the same order as the lockstep
/// core does, however the two topics' wake-ups interleave.
pub fn run(bus: &Bus, config: LioConfig) -> anyhow::Result<()> {
    let imu = bus.subscriber::<Imu>()?;
    let scans = bus.subscriber::<LidarScan>()?;
    let mut shell = LioShell {
        lio: Lio::new(config),
        odometry: bus.publisher::<Odometry>()?,
        registered: bus.publisher::<RegisteredScan>()?,
        errors: ErrorLog::default(),
        failure: None,
    };
    let waiter = bus.waiter()?;
    let _attached = [waiter.attach(&imu)?, waiter.attach(&scans)?];
    let mut status = StatusReporter::new(bus, "lio", Duration::from_secs(1))?;
    tracing::info!("lio: running");
    loop {
        let wake = waiter.wait(Duration::from_millis(100))?;
        shell.take_imu(&imu)?;
        scans.clear_wakeups();
        while scans.receive_one(|scan| {
            if let Err(e) = shell.take_imu(&imu) {
                shell.failure.get_or_insert(e);
            }
            shell.process(scan);
        })? {
            if let Some(e) = shell.failure.take() {
                return Err(e.into());
            }
        }
        let counters = shell.counters(&imu, &scans);
        if stop_or_report(wake, &mut status, &counters, "lio", || {
            format!("{} odometry out", shell.odometry.stats().sent)
        }) {
            return Ok(());
        }
    }
}

struct LioShell {
    lio: Lio,
    odometry: Publisher<Odometry>,
    registered: Publisher<RegisteredScan>,
    errors: ErrorLog,
    failure: Option<BusError>,
}

impl LioShell {
    fn take_imu(&mut self, input: &Subscriber<Imu>) -> Result<usize, BusError> {
        input.drain(|sample| {
            if let Err(e) = self.lio.push_imu(sample) {
                self.errors.report("imu", &e);
            }
        })
    }

    /// The scan joins the map after its odometry is out: the map's growth is not on the
    /// way to the motor command.
    fn process(&mut self, scan: &LidarScan) {
        let estimate = match self.lio.estimate_scan(scan) {
            Ok(estimate) => estimate,
            Err(e) => {
                self.errors.report("lidar/scan", &e);
                return;
            }
        };
        if let Err(e) = self.publish(scan, &estimate) {
            self.failure.get_or_insert(e);
        }
        self.lio.add_scan_to_map();
    }

    fn publish(
        &mut self,
        scan: &LidarScan,
        estimate: &aeos_lio::odometry::LioEstimate,
    ) -> Result<(), BusError> {
        let seq = self.odometry.stats().sent;
        let mut registered = self.registered.loan_zeroed()?;
        write_registered(
            estimate.time_ns,
            self.lio.registered_points(),
            &mut registered,
        );
        registered.trace = Trace::derived(&scan.trace, seq);
        registered.trace.stamp(Stage::Lio, monotonic_ns());
        registered.send()?;
        let mut odometry = self.odometry.loan_zeroed()?;
        write_odometry(estimate, &mut odometry);
        odometry.trace = Trace::derived(&scan.trace, seq);
        odometry.trace.stamp(Stage::Lio, monotonic_ns());
        odometry.send()?;
        Ok(())
    }

    fn counters(&self, imu: &Subscriber<Imu>, scans: &Subscriber<LidarScan>) -> ServiceCounters {
        let (i, s) = (imu.stats(), scans.stats());
        let (o, r) = (self.odometry.stats(), self.registered.stats());
        ServiceCounters {
            messages_in: i.received + s.received,
            messages_out: o.sent + r.sent,
            drops: o.dropped + r.dropped,
            sequence_gaps: s.gaps,
            input_errors: self.errors.count(),
        }
    }
}
