//! `aeos fly --lockstep`: the closed loop in this one process, one scan at a time,
//! deterministic; the log it writes holds what the recorder would record.

use std::path::Path;

use aeos_pipeline::{ClosedLoop, ClosedLoopConfig, Produced, Recorder};
use aeos_replay::{FlightWriter, MessageBuf, WriterOptions};
use aeos_types::{Message, MessageKind, MonotonicClock};
use indicatif::ProgressBar;

use crate::commands::sim::FlightArgs;

pub struct LockstepFlight<'a> {
    pub flight: &'a FlightArgs,
    pub config: ClosedLoopConfig,
    pub duration_s: f64,
}

/// Flies and writes `log`; returns the number of control periods flown.
pub fn fly(setup: LockstepFlight<'_>, log: &Path, bar: &ProgressBar) -> anyhow::Result<u64> {
    let (scene, trajectory) = setup.flight.load()?;
    let options = WriterOptions {
        sensor: Some(setup.config.sim.sensor.clone()),
        ..WriterOptions::default()
    };
    let mut closed_loop = ClosedLoop::new(scene, trajectory, setup.config)?;
    let mut log = LogRecorder {
        writer: FlightWriter::create(log, options)?,
        buf: MessageBuf::new(MessageKind::Odometry),
    };
    let end_ns = closed_loop.time_ns() + (setup.duration_s * 1e9) as u64;
    let mut command: Option<f64> = None;
    let mut periods = 0u64;
    while closed_loop.time_ns() < end_ns.min(closed_loop.sim().trajectory().end_ns()) {
        let Some(out) = closed_loop.step(command, &MonotonicClock, &mut log)? else {
            break;
        };
        command = out.command.or(command);
        periods += 1;
        bar.inc(1);
    }
    log.writer.finish()?;
    Ok(periods)
}

/// Writes what the loop produces into the flight log, as the recorder would.
struct LogRecorder {
    writer: FlightWriter,
    buf: MessageBuf,
}

impl LogRecorder {
    fn write<T: Message>(&mut self, message: &T) -> Result<(), aeos_replay::LogError> {
        let kind = MessageKind::from_topic(T::TOPIC).ok_or_else(|| {
            aeos_replay::LogError::UnknownTopic {
                topic: T::TOPIC.to_string(),
                known: "the logged topics".to_string(),
            }
        })?;
        self.buf
            .fill(kind, &bytemuck::bytes_of(message)[..message.used_len()]);
        self.writer.write(&self.buf, 0)
    }
}

impl Recorder for LogRecorder {
    fn record(
        &mut self,
        produced: Produced<'_>,
    ) -> Result<(), Box<dyn std::error::Error + Send + Sync>> {
        match produced {
            Produced::Encoder(m) => self.write(m)?,
            Produced::Registered(m) => self.write(m)?,
            Produced::Odometry(m) => self.write(m)?,
            Produced::Profile(m) => self.write(m)?,
            Produced::Command(m) => self.write(m)?,
            Produced::GroundTruth(m) => self.write(m)?,
            Produced::Scan(_) => {}
        }
        Ok(())
    }
}
