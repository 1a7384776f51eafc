//! SIGTERM ends a copy-transport wait as it ends a zero-copy one (its own test binary: the
//! signal reaches the whole process).

use std::time::Duration;

use aeos_bus::{Bus, BusConfig, Delivery, Transport, Wake};
use aeos_types::LidarScan;

#[test]
fn sigterm_stops_a_copy_wait() {
    let config = BusConfig {
        domain: format!("c{}_stop", std::process::id()),
        delivery: Delivery::Realtime,
        transport: Transport::Copy,
        ..BusConfig::default()
    };
    {
        let bus = Bus::open(config.clone(), "stop_test").expect("bus");
        let _publisher = bus.publisher::<LidarScan>().expect("publisher");
        let subscriber = bus.subscriber::<LidarScan>().expect("subscriber");
        let waiter = bus.waiter().expect("waiter");
        let _attached = waiter.attach(&subscriber).expect("attach");
        assert_eq!(
            waiter.wait(Duration::from_millis(10)).expect("wait"),
            Wake::Timeout
        );
        // SAFETY: pthread_self is always valid for the calling thread.
        let waiting = unsafe { libc::pthread_self() };
        let signaller = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(200));
            // SAFETY: the waiting thread is alive (it joins us below); the iceoryx2 handler
            // for SIGTERM is installed by the waiter.
            unsafe { libc::pthread_kill(waiting, libc::SIGTERM) };
        });
        // A 20 s wait that the signal ends: Stop, not Timeout.
        let wake = waiter.wait(Duration::from_secs(20)).expect("wait");
        assert_eq!(wake, Wake::Stop);
        signaller.join().expect("signaller");
    }
    let _ = Bus::close_domain(&config);
}
