//! A restarted LIO goes on from where the one before it was, instead of from the origin.
//! After each scan the LIO service writes its pose, velocity and time to a small journal
//! file of the domain's (in this user's private directory); a LIO that starts and finds a
//! fresh journal (written less than [`FRESH`] ago) starts the filter there, carried forward at
//! the journal's velocity to its first IMU sample, with an empty map that its first scan
//! builds. A clean stop removes the journal, so the next run starts at the origin.
//!
//! What is not carried over: the IMU biases and the covariance (they start as at a fresh
//! start), and the map.

use std::io::Read;
use std::os::unix::fs::FileExt;
use std::path::PathBuf;
use std::time::Duration;

use aeos_lio::LioStage;
use aeos_types::{
    Clock, Imu, Inbox, Inboxes, InputErrors, Outboxes, PipelineStage, RigidTransform,
};
use glam::{DQuat, DVec3};

/// A journal older than this is of another run.
pub const FRESH: Duration = Duration::from_secs(3);

const MAGIC: &[u8; 8] = b"AEOSLIO1";
/// Magic, time, 3 position, 4 rotation (xyzw), 3 velocity, then a SHA-1 of what precedes.
const BODY: usize = 8 + 8 + 10 * 8;
const LEN: usize = BODY + 20;

/// The state a restarted LIO starts from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JournalEntry {
    pub time_ns: u64,
    pub world_from_body: RigidTransform,
    pub velocity: DVec3,
}

impl JournalEntry {
    fn encode(&self) -> [u8; LEN] {
        let mut bytes = [0u8; LEN];
        bytes[..8].copy_from_slice(MAGIC);
        bytes[8..16].copy_from_slice(&self.time_ns.to_le_bytes());
        let t = self.world_from_body.translation;
        let q = self.world_from_body.rotation;
        let v = self.velocity;
        let values = [t.x, t.y, t.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z];
        for (i, value) in values.iter().enumerate() {
            bytes[16 + 8 * i..24 + 8 * i].copy_from_slice(&value.to_le_bytes());
        }
        let digest = sha1_smol::Sha1::from(&bytes[..BODY]).digest().bytes();
        bytes[BODY..].copy_from_slice(&digest);
        bytes
    }

    /// None for anything but a whole, finite entry (a torn write included).
    fn decode(bytes: &[u8]) -> Option<Self> {
        if bytes.len() != LEN || &bytes[..8] != MAGIC {
            return None;
        }
        let digest = sha1_smol::Sha1::from(&bytes[..BODY]).digest().bytes();
        if bytes[BODY..] != digest {
            return None;
        }
        let f = |i: usize| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[16 + 8 * i..24 + 8 * i]);
            f64::from_le_bytes(b)
        };
        let mut time = [0u8; 8];
        time.copy_from_slice(&bytes[8..16]);
        let entry = Self {
            time_ns: u64::from_le_bytes(time),
            world_from_body: RigidTransform {
                translation: DVec3::new(f(0), f(1), f(2)),
                rotation: DQuat::from_xyzw(f(3), f(4), f(5), f(6)).normalize(),
            },
            velocity: DVec3::new(f(7), f(8), f(9)),
        };
        let finite = entry.world_from_body.translation.is_finite()
            && entry.world_from_body.rotation.is_finite()
            && entry.velocity.is_finite();
        finite.then_some(entry)
    }

    /// This state carried forward to `time_ns` at its velocity.
    fn carried_to(&self, time_ns: u64) -> RigidTransform {
        let dt = time_ns.saturating_sub(self.time_ns) as f64 * 1e-9;
        RigidTransform {
            translation: self.world_from_body.translation + self.velocity * dt,
            rotation: self.world_from_body.rotation,
        }
    }
}

/// The journal file of a domain's LIO.
pub struct StateJournal {
    path: PathBuf,
    file: Option<std::fs::File>,
}

impl StateJournal {
    pub fn for_domain(domain: &str) -> anyhow::Result<Self> {
        let space = aeos_bus::user_space::user_space()?;
        Ok(Self::at(space.dir().join(format!("lio-{domain}.journal"))))
    }

    pub fn at(path: PathBuf) -> Self {
        Self { path, file: None }
    }

    /// The entry of a LIO that ran until less than [`FRESH`] ago; a stale or damaged
    /// journal is removed.
    pub fn take_fresh(&self) -> Option<JournalEntry> {
        let mut bytes = Vec::new();
        let mut file = std::fs::File::open(&self.path).ok()?;
        let age = file
            .metadata()
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.elapsed().ok());
        let read = file.read_to_end(&mut bytes).is_ok();
        let entry = read.then(|| JournalEntry::decode(&bytes)).flatten();
        match (entry, age) {
            (Some(entry), Some(age)) if age < FRESH => Some(entry),
            _ => {
                tracing::info!("{}: stale or damaged, removed", self.path.display());
                let _ = std::fs::remove_file(&self.path);
                None
            }
        }
    }

    /// Writes `entry` in place of the last one (one small write; a torn one fails its
    /// checksum).
    pub fn write(&mut self, entry: &JournalEntry) -> std::io::Result<()> {
        if self.file.is_none() {
            self.file = Some(
                std::fs::OpenOptions::new()
                    .write(true)
                    .create(true)
                    .truncate(false)
                    .open(&self.path)?,
            );
        }
        match &self.file {
            Some(file) => file.write_all_at(&entry.encode(), 0),
            None => Ok(()),
        }
    }

    pub fn remove(&mut self) {
        self.file = None;
        let _ = std::fs::remove_file(&self.path);
    }
}

/// The LIO stage with its journal: it starts from a fresh journal's state when there is
/// one, and journals each scan's estimate.
pub struct JournaledLio {
    stage: LioStage,
    journal: StateJournal,
    resume_from: Option<JournalEntry>,
    journaled_scans: u64,
    warned: bool,
}

impl JournaledLio {
    pub fn new(stage: LioStage, journal: StateJournal) -> Self {
        let resume_from = journal.take_fresh();
        if let Some(entry) = &resume_from {
            let t = entry.world_from_body.translation;
            tracing::warn!(
                "lio: restarted; going on from the last journaled state (t {:.3} s, at [{:.2}, {:.2}, {:.2}] m) with an empty map",
                entry.time_ns as f64 * 1e-9,
                t.x,
                t.y,
                t.z
            );
        }
        Self {
            stage,
            journal,
            resume_from,
            journaled_scans: 0,
            warned: false,
        }
    }

    /// Starts the filter from the journal at the first IMU sample after it; false while
    /// none has come.
    fn resumed(&mut self, imu: &mut dyn Inbox<Imu>) -> bool {
        let Some(entry) = self.resume_from else {
            return true;
        };
        let mut first = None;
        while first.is_none()
            && imu.take_one(&mut |m: &Imu| {
                if m.time_ns > entry.time_ns {
                    first = Some(*m);
                }
            })
        {}
        let Some(sample) = first else {
            return false;
        };
        self.stage.start_at(
            sample.time_ns,
            entry.carried_to(sample.time_ns),
            entry.velocity,
        );
        let _ = self.stage.take_imu(&sample);
        self.resume_from = None;
        true
    }
}

impl PipelineStage for JournaledLio {
    const NAME: &'static str = LioStage::NAME;
    type Inputs = <LioStage as PipelineStage>::Inputs;
    type Outputs = <LioStage as PipelineStage>::Outputs;
    const GAP_COUNTED_INPUTS: usize = LioStage::GAP_COUNTED_INPUTS;

    fn turn(
        &mut self,
        (scans, imu): Inboxes<'_, Self>,
        outputs: Outboxes<'_, Self>,
        clock: &dyn Clock,
        errors: &mut dyn InputErrors,
    ) {
        if !self.resumed(imu) {
            // No IMU after the journal's time yet: the scans wait (a realtime inbox drops
            // what it cannot hold).
            return;
        }
        self.stage.turn((scans, imu), outputs, clock, errors);
        if let Some((estimate, scans_estimated)) = self.stage.last_estimate() {
            if scans_estimated != self.journaled_scans {
                self.journaled_scans = scans_estimated;
                let q = estimate.state.rotation.quaternion();
                let p = estimate.state.position;
                let v = estimate.state.velocity;
                let entry = JournalEntry {
                    time_ns: estimate.time_ns,
                    world_from_body: RigidTransform {
                        rotation: DQuat::from_xyzw(q.i, q.j, q.k, q.w),
                        translation: DVec3::new(p.x, p.y, p.z),
                    },
                    velocity: DVec3::new(v.x, v.y, v.z),
                };
                if let Err(e) = self.journal.write(&entry) {
                    if !std::mem::replace(&mut self.warned, true) {
                        tracing::warn!("lio: cannot journal its state (a restart would start at the origin): {e}");
                    }
                }
            }
        }
    }

    fn after_turn(&mut self, outputs: Outboxes<'_, Self>, clock: &dyn Clock) {
        self.stage.after_turn(outputs, clock);
    }

    fn finish(&mut self, outputs: Outboxes<'_, Self>, clock: &dyn Clock) {
        self.stage.finish(outputs, clock);
        self.journal.remove();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn entry() -> JournalEntry {
        JournalEntry {
            time_ns: 14_000_000_000,
            world_from_body: RigidTransform {
                rotation: DQuat::from_rotation_z(0.7),
                translation: DVec3::new(12.5, -3.0, 1.5),
            },
            velocity: DVec3::new(2.0, 0.5, 0.0),
        }
    }

    #[test]
    fn an_entry_round_trips_and_a_damaged_one_is_refused() {
        let e = entry();
        let bytes = e.encode();
        let back = JournalEntry::decode(&bytes).expect("decoded");
        assert_eq!(back.time_ns, e.time_ns);
        assert!(
            (back.world_from_body.translation - e.world_from_body.translation).length() < 1e-12
        );
        for i in [0, 9, 40, LEN - 1] {
            let mut torn = bytes;
            torn[i] ^= 0x10;
            assert_eq!(JournalEntry::decode(&torn), None, "byte {i}");
        }
        assert_eq!(JournalEntry::decode(&bytes[..LEN - 1]), None);
        let carried = e.carried_to(e.time_ns + 500_000_000);
        assert!((carried.translation - DVec3::new(13.5, -2.75, 1.5)).length() < 1e-12);
    }

    #[test]
    fn a_fresh_journal_is_taken_and_a_removed_one_is_not() {
        let dir = tempfile::tempdir().expect("tempdir");
        let mut journal = StateJournal::at(dir.path().join("lio.journal"));
        assert_eq!(journal.take_fresh(), None);
        journal.write(&entry()).expect("write");
        let later = JournalEntry {
            time_ns: entry().time_ns + 100_000_000,
            ..entry()
        };
        journal.write(&later).expect("write over");
        assert_eq!(journal.take_fresh(), Some(later));
        journal.remove();
        assert_eq!(journal.take_fresh(), None);
        std::fs::write(dir.path().join("lio.journal"), b"garbage").expect("write");
        assert_eq!(journal.take_fresh(), None, "a damaged journal");
        assert!(
            !dir.path().join("lio.journal").exists(),
            "and it is removed"
        );
    }
}
