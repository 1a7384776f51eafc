//! The zero-copy transport, both sides: `aeos-bus` (iceoryx2 shared memory).

use std::fs;
use std::io;
use std::process::Child;
use std::time::{Duration, Instant};

use aeos_bus::{monotonic_ns, Bus, BusConfig, Delivery, Subscriber, Wake};
use aeos_types::{LidarScan, Stage};
use hdrhistogram::Histogram;

use super::error::bus_error;
use super::payload::fill_scan;
use super::peer_args::PeerArgs;
use super::peer_process::Peer;
use super::recorder::Recorder;
use super::remove_on_drop::RemoveOnDrop;
use super::results::{read_results, results_path, PeerOutcome};
use super::run::paced_send;
use super::{BenchError, HopBenchConfig, Transport, WakeMode};
use super::{EXIT_TIMEOUT, HANDSHAKE_TIMEOUT, POLL_CHECK_EVERY};

/// Pause between the handshake and the first message: the bus subscriber's port is visible
/// to the publisher a moment before its wake-up listener exists.
const SETTLE: Duration = Duration::from_millis(50);
/// Interval of the end markers the zero-copy publisher sends until the peer exits, so that a
/// peer whose last message was dropped still finishes at once.
const END_MARKER_INTERVAL: Duration = Duration::from_millis(20);

/// Publishes the run's messages to a peer process over `aeos-bus`; returns their latencies
/// and how many measured ones reached no subscriber.
pub(super) fn measure(
    config: &HopBenchConfig,
    wake: WakeMode,
    spawn_peer: &dyn Fn(&[String]) -> io::Result<Child>,
    tag: &str,
    scratch: &std::path::Path,
) -> Result<(Histogram<u64>, u64), BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let bus_config = BusConfig {
        domain: format!("bench{tag}"),
        delivery: Delivery::Realtime,
        // The project's iceoryx2.toml when there is one; absolute, for the peer's sake.
        iceoryx2_config: BusConfig::from_env()
            .iceoryx2_config
            .map(|p| fs::canonicalize(&p).unwrap_or(p)),
        ..BusConfig::default()
    };
    let out = results_path(scratch, tag, T);
    let _remove_results = RemoveOnDrop(out.clone());
    let mut args = PeerArgs::new(T, wake, config, out.clone());
    args.domain = Some(bus_config.domain.clone());
    args.iceoryx2_config = bus_config.iceoryx2_config.clone();

    // Returns how many measured messages reached no subscriber (real-time drops).
    let run = || -> Result<u64, BenchError> {
        let bus = Bus::open(bus_config.clone(), "bench_publisher")
            .map_err(bus_error(T, "cannot join the bus"))?;
        let mut publisher = bus
            .publisher::<LidarScan>()
            .map_err(bus_error(T, "cannot create the publisher"))?;
        let mut peer = Peer::spawn(spawn_peer, &args)?;

        let start = Instant::now();
        while publisher.subscriber_count() < 1 {
            peer.check_alive("subscribed")?;
            if start.elapsed() > HANDSHAKE_TIMEOUT {
                return Err(peer.timeout("subscribe to lidar/scan", HANDSHAKE_TIMEOUT));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        std::thread::sleep(SETTLE);

        let points = config.points;
        let warmup = args.warmup;
        let mut dropped = 0;
        paced_send(config, &mut peer, |seq, peer| {
            let mut loan = publisher
                .loan_zeroed()
                .map_err(bus_error(T, "cannot loan a sample"))?;
            fill_scan(&mut loan, seq, points);
            loan.trace.stamp(Stage::Source, monotonic_ns());
            let reached = loan.send().map_err(bus_error(T, "cannot send"))?;
            if reached == 0 {
                // Either real-time delivery dropped it (the peer's buffer was full: the
                // peer counts it as lost) or the subscriber has gone.
                peer.check_alive("received every message")?;
                if publisher.subscriber_count() == 0 {
                    // The peer is leaving: name its exit status if it comes soon.
                    peer.check_alive_for(Duration::from_secs(1), "received every message")?;
                    return Err(BenchError::Payload {
                        transport: T,
                        seq,
                        reason: "no subscriber is connected any more".into(),
                    });
                }
                tracing::debug!("{T}: message seq {seq} reached no subscriber");
                if seq >= warmup {
                    dropped += 1;
                }
            }
            Ok(())
        })?;

        // End markers (seq = total, not measured) until the peer exits, in case real-time
        // delivery dropped its last message.
        let total = args.total();
        let mut last_marker = Instant::now();
        peer.wait_success(EXIT_TIMEOUT, || {
            if last_marker.elapsed() >= END_MARKER_INTERVAL {
                last_marker = Instant::now();
                let mut loan = publisher
                    .loan_zeroed()
                    .map_err(bus_error(T, "cannot loan an end marker"))?;
                loan.trace.seq = total;
                loan.send()
                    .map_err(bus_error(T, "cannot send an end marker"))?;
            }
            Ok(())
        })?;
        Ok(dropped)
    };
    let result = run();
    // Every process of the domain has gone (the peer exited or was killed and reaped, our
    // bus was dropped): remove what is left of the domain.
    match Bus::close_domain(&bus_config) {
        Ok(left) if left.is_empty() => {}
        Ok(left) => tracing::warn!("{T}: shared memory left behind: {left:?}"),
        Err(e) => tracing::warn!("{T}: cannot close bus domain {}: {e}", bus_config.domain),
    }
    let dropped = result?;
    let outcome = read_results(T, &out)?;
    // The publisher's count of drops and the peer's count of receipts must add up.
    let measured = outcome.latencies.len() as u64;
    if measured + dropped != args.messages {
        return Err(BenchError::Results {
            transport: T,
            path: out.clone(),
            reason: format!(
                "the peer measured {measured} and the publisher saw {dropped} dropped, \
                 of {} messages sent",
                args.messages
            ),
        });
    }
    Ok((outcome.histogram(T)?, dropped))
}

/// The peer side: subscribes and records every message.
pub(super) fn receive(args: &PeerArgs) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let config = BusConfig {
        domain: args.domain.clone().unwrap_or_default(),
        delivery: Delivery::Realtime,
        iceoryx2_config: args.iceoryx2_config.clone(),
        ..BusConfig::default()
    };
    let bus = Bus::open(config, "bench_peer").map_err(bus_error(T, "cannot join the bus"))?;
    let subscriber = bus
        .subscriber::<LidarScan>()
        .map_err(bus_error(T, "cannot create the subscriber"))?;
    match args.wake {
        WakeMode::Event => receive_on_event(args, &bus, &subscriber),
        WakeMode::Poll => receive_polling(args, &bus, &subscriber),
    }
}

/// Sleeps in a waiter until the publisher's event, then drains.
fn receive_on_event(
    args: &PeerArgs,
    bus: &Bus,
    subscriber: &Subscriber<LidarScan>,
) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let deadline = Instant::now() + args.run_for;
    let waiter = bus
        .waiter()
        .map_err(bus_error(T, "cannot create the waiter"))?;
    let _attached = waiter
        .attach(subscriber)
        .map_err(bus_error(T, "cannot attach the subscriber"))?;

    let mut recorder = Recorder::new(args);
    let mut last_message = Instant::now();
    while !recorder.is_done() {
        let now = Instant::now();
        if recorder.out_of_time(T, now, deadline, last_message)? {
            break;
        }
        let timeout = Duration::from_millis(100).min(deadline - now);
        if waiter
            .wait(timeout)
            .map_err(bus_error(T, "cannot wait for messages"))?
            == Wake::Stop
        {
            return Err(BenchError::Interrupted { transport: T });
        }
        let mut failed = None;
        let drained = subscriber
            .drain(|scan| {
                if failed.is_none() {
                    failed = recorder.on_message(scan).err();
                }
            })
            .map_err(bus_error(T, "cannot receive"))?;
        if let Some(e) = failed {
            return Err(e);
        }
        if drained > 0 {
            last_message = Instant::now();
        }
    }
    Ok(recorder.finish())
}

/// Spins on the subscriber's non-blocking receive: no waiter, no sleep.
fn receive_polling(
    args: &PeerArgs,
    bus: &Bus,
    subscriber: &Subscriber<LidarScan>,
) -> Result<PeerOutcome, BenchError> {
    const T: Transport = Transport::ZeroCopy;
    let deadline = Instant::now() + args.run_for;
    let mut recorder = Recorder::new(args);
    let mut last_message = Instant::now();
    let mut idle_spins: u32 = 0;
    while !recorder.is_done() {
        let mut failed = None;
        let received = subscriber
            .receive_one(|scan| failed = recorder.on_message(scan).err())
            .map_err(bus_error(T, "cannot receive"))?;
        if let Some(e) = failed {
            return Err(e);
        }
        if received {
            // After the stamp, so outside the hop: the publisher's wake-up events, which
            // nobody waits on here, are read so that they do not pile up.
            subscriber.clear_wakeups();
            last_message = Instant::now();
            idle_spins = 0;
            continue;
        }
        idle_spins = idle_spins.wrapping_add(1);
        if idle_spins.is_multiple_of(POLL_CHECK_EVERY) {
            let now = Instant::now();
            if recorder.out_of_time(T, now, deadline, last_message)? {
                break;
            }
            if bus.termination_requested() {
                return Err(BenchError::Interrupted { transport: T });
            }
        }
        std::hint::spin_loop();
    }
    Ok(recorder.finish())
}
