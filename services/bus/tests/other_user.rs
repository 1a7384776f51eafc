//! Another local user (`nobody`, run by this test as a child process) can neither block a
//! domain's start, nor inject a message into it, nor read one from it, over both
//! transports. Runs where the test may switch users (as root); elsewhere it says it was
//! skipped.

mod common;

use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::os::unix::process::CommandExt;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use aeos_bus::{Bus, BusConfig, Delivery, Transport};
use aeos_types::Imu;
use common::DomainGuard;

const NOBODY: u32 = 65534;
const ROLE: &str = "AEOS_OTHER_USER_ROLE";
const DOMAIN: &str = "AEOS_OTHER_USER_DOMAIN";
const TRANSPORT: &str = "AEOS_OTHER_USER_TRANSPORT";
const PREFIX: &str = "AEOS_OTHER_USER_PREFIX";
/// The mark of every message `nobody` publishes.
const INJECTED: u64 = 0xBAD0_0000;

fn config(domain: &str, transport: Transport) -> BusConfig {
    BusConfig {
        domain: domain.to_string(),
        delivery: Delivery::Realtime,
        max_block: Duration::from_secs(1),
        transport,
        iceoryx2_config: None,
    }
}

fn transports() -> Vec<Transport> {
    let mut all = vec![Transport::ZeroCopy];
    if Transport::Copy.is_built() {
        all.push(Transport::Copy);
    }
    all
}

fn imu(time_ns: u64) -> Imu {
    let mut m: Imu = bytemuck::Zeroable::zeroed();
    m.time_ns = time_ns;
    m
}

/// What the child does as `nobody`, told by its environment.
#[test]
fn as_the_other_user() {
    let Ok(role) = std::env::var(ROLE) else {
        return; // only as the child of the tests below
    };
    let domain = std::env::var(DOMAIN).unwrap_or_default();
    let transport = match std::env::var(TRANSPORT).as_deref() {
        Ok("copy") => Transport::Copy,
        _ => Transport::ZeroCopy,
    };
    match role.as_str() {
        // Everything under a fixed name that an earlier version used, or that iceoryx2 uses
        // by default, made first and left writable by all.
        "squat" => {
            for dir in [
                "/tmp/iceoryx2".to_string(),
                format!("/tmp/aeos-{domain}-uds"),
                "/tmp/aeos-owners-0".to_string(),
            ] {
                let _ = std::fs::create_dir_all(&dir);
                let _ = std::fs::set_permissions(&dir, std::fs::Permissions::from_mode(0o777));
            }
            // The attack of the report: a node in the domain's former names (prefix
            // `<domain>_`, iceoryx2's default root), left behind, and 8 bytes written into
            // its node-management segment, which iceoryx2 makes writable by all.
            use iceoryx2::prelude::*;
            let mut old_names = Config::default();
            old_names.global.prefix =
                FileName::new(format!("{domain}_").as_bytes()).expect("prefix");
            match NodeBuilder::new()
                .config(&old_names)
                .create::<ipc::Service>()
            {
                Ok(node) => std::mem::forget(node),
                // (where /tmp/iceoryx2 is already another user's)
                Err(e) => eprintln!("no node in the former names: {e:?}"),
            }
            for entry in std::fs::read_dir("/dev/shm")
                .expect("list /dev/shm")
                .flatten()
            {
                let name = entry.file_name().to_string_lossy().to_string();
                if name.starts_with(&format!("{domain}_")) && name.ends_with(".global_mgmt") {
                    std::fs::write(entry.path(), [0xffu8; 8]).expect("write the segment");
                }
            }
        }
        // Every file of root's in /dev/shm (their names are visible) opened for writing.
        "write-shm" => {
            // (root's prefix, which nobody could have read off /dev/shm's listing)
            let prefix = std::env::var(PREFIX).expect("prefix");
            let mut writable = Vec::new();
            for entry in std::fs::read_dir("/dev/shm")
                .expect("list /dev/shm")
                .flatten()
            {
                let path = entry.path();
                let of_domain = path
                    .to_string_lossy()
                    .starts_with(&format!("/dev/shm/{prefix}"));
                let theirs = entry.metadata().map(|m| m.uid() == 0).unwrap_or(false);
                if !of_domain {
                    continue;
                }
                if theirs && std::fs::OpenOptions::new().write(true).open(&path).is_ok() {
                    writable.push(path);
                }
            }
            assert!(writable.is_empty(), "nobody could write {writable:?}");
        }
        "publish" => {
            let bus = Bus::open(config(&domain, transport), "intruder").expect("bus");
            let mut publisher = bus.publisher::<Imu>().expect("publisher");
            let start = Instant::now();
            let mut seq = 0;
            while start.elapsed() < Duration::from_secs(2) {
                let _ = publisher.publish_copy(&imu(INJECTED + seq));
                seq += 1;
                std::thread::sleep(Duration::from_millis(5));
            }
            drop(publisher);
            let _ = Bus::close_domain(&config(&domain, transport));
        }
        "subscribe" => {
            let bus = Bus::open(config(&domain, transport), "eavesdropper").expect("bus");
            let subscriber = bus.subscriber::<Imu>().expect("subscriber");
            let start = Instant::now();
            let mut heard = 0;
            while start.elapsed() < Duration::from_secs(2) {
                // (its own intruder's messages, in its own space, do not count)
                let _ = subscriber.drain(|m| heard += usize::from(m.time_ns < INJECTED));
                std::thread::sleep(Duration::from_millis(5));
            }
            drop(subscriber);
            let _ = Bus::close_domain(&config(&domain, transport));
            assert_eq!(heard, 0, "nobody read root's messages");
        }
        other => panic!("unknown role {other}"),
    }
}

struct Squatted(String);

impl Drop for Squatted {
    fn drop(&mut self) {
        remove_squatted(&self.0);
    }
}

struct OtherUser {
    state: PathBuf,
    domain: String,
}

impl OtherUser {
    fn new(test: &str, domain: &str) -> Self {
        let state = PathBuf::from(format!(
            "/tmp/aeos-other-user-test-{}-{test}",
            std::process::id()
        ));
        let _ = std::fs::remove_dir_all(&state);
        Self {
            state,
            domain: domain.to_string(),
        }
    }

    fn spawn(&self, role: &str, domain: &str, transport: Transport) -> std::process::Child {
        std::process::Command::new(std::env::current_exe().expect("test binary"))
            .args(["--exact", "as_the_other_user", "--test-threads", "1"])
            .env(ROLE, role)
            .env(DOMAIN, domain)
            .env(TRANSPORT, transport.as_str())
            .env(
                PREFIX,
                config(domain, transport).prefix().unwrap_or_default(),
            )
            .env("AEOS_STATE_DIR", &self.state)
            .env("HOME", "/nonexistent")
            .env_remove("XDG_RUNTIME_DIR")
            .uid(NOBODY)
            .gid(NOBODY)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .expect("spawn as nobody")
    }

    fn run(&self, role: &str, domain: &str, transport: Transport) {
        finish(self.spawn(role, domain, transport), role);
    }
}

fn finish(child: std::process::Child, role: &str) {
    let out = child.wait_with_output().expect("wait");
    assert!(
        out.status.success(),
        "nobody's {role} failed: {}\n{}{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Drop for OtherUser {
    fn drop(&mut self) {
        // nobody's own space: its directory and its files in /dev/shm, named by its key.
        let kept = std::fs::read_to_string(self.state.join("bus.key")).unwrap_or_default();
        if let Some(key) = kept.split_whitespace().nth(1) {
            let _ = std::fs::remove_dir_all(format!("/tmp/aeos-{key}"));
            let prefix = aeos_bus::user_space::prefix_of(key, &self.domain);
            for entry in std::fs::read_dir("/dev/shm")
                .into_iter()
                .flatten()
                .flatten()
            {
                if entry.file_name().to_string_lossy().starts_with(&prefix) {
                    let _ = std::fs::remove_file(entry.path());
                }
            }
        }
        let _ = std::fs::remove_dir_all(&self.state);
    }
}

fn may_switch_users() -> bool {
    // SAFETY: geteuid has no preconditions.
    let root = unsafe { libc::geteuid() } == 0;
    if !root {
        eprintln!("skipped: switching to nobody needs root");
    }
    root
}

#[test]
fn another_user_can_neither_block_nor_inject_nor_read() {
    if !may_switch_users() {
        return;
    }
    for transport in transports() {
        // As long as a domain may be (32), so that every path of its stays in bounds.
        let domain = format!("u{:0>8}_{:_<22}", std::process::id(), transport.as_str());
        assert_eq!(domain.len(), 32);
        let other = OtherUser::new(&transport.as_str()[..1], &domain);
        other.run("squat", &domain, transport);
        let _squatted = Squatted(domain.clone());

        let _guard = DomainGuard(config(&domain, transport));
        let bus = Bus::open(config(&domain, transport), "owner").expect("a squatted start");
        let mut publisher = bus.publisher::<Imu>().expect("publisher");
        let subscriber = bus.subscriber::<Imu>().expect("subscriber");

        // nobody publishes on the same domain and topic for 2 s, while root does.
        let intruder = other.spawn("publish", &domain, transport);
        let eavesdropper = other.spawn("subscribe", &domain, transport);
        let (mut own, mut injected) = (0u64, 0u64);
        let start = Instant::now();
        let mut seq = 0;
        while start.elapsed() < Duration::from_secs(3) {
            let _ = publisher.publish_copy(&imu(seq));
            seq += 1;
            subscriber
                .drain(|m| {
                    if m.time_ns >= INJECTED {
                        injected += 1;
                    } else {
                        own += 1;
                    }
                })
                .expect("drain");
            std::thread::sleep(Duration::from_millis(5));
        }
        finish(intruder, "publish");
        finish(eavesdropper, "subscribe");
        assert_eq!(injected, 0, "{transport:?}: nobody's messages arrived");
        assert!(own > 0, "{transport:?}: root's own messages did not arrive");

        // What root has in /dev/shm, nobody can see but not write.
        other.run("write-shm", &domain, transport);
        drop(subscriber);
        drop(publisher);
        drop(bus);
    }
}

/// Removes what the squatting child made (root may remove other users' files).
fn remove_squatted(domain: &str) {
    for dir in [
        "/tmp/iceoryx2".to_string(),
        format!("/tmp/aeos-{domain}-uds"),
        "/tmp/aeos-owners-0".to_string(),
    ] {
        let squatted = std::fs::metadata(&dir).is_ok_and(|m| m.uid() == NOBODY);
        if squatted {
            let _ = std::fs::remove_dir_all(&dir);
        }
    }
    for entry in std::fs::read_dir("/dev/shm")
        .into_iter()
        .flatten()
        .flatten()
    {
        if entry
            .file_name()
            .to_string_lossy()
            .starts_with(&format!("{domain}_"))
        {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}
