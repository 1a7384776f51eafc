//! The reward's voxel count per scan on one core: a 20,000-point scan's 0.5 m voxels
//! counted against an episode's voxels seen so far, with the LIO's FxHash-style hasher (what
//! `RewardState` uses) beside the same count with std's SipHash, alternating run by run.
//! Run: `cargo bench -p aeos-learn --bench reward`.

use std::collections::HashSet;
use std::hash::BuildHasher;
use std::hint::black_box;
use std::time::Instant;

use aeos_controller::SplitMix64;
use aeos_learn::reward::{RewardConfig, RewardState};
use aeos_lio::voxel_map::FxBuildHasher;
use aeos_types::RegisteredScan;

const POINTS: usize = 20_000;
const SCANS: usize = 600;

fn percentile(sorted: &[f64], p: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// A scan of a 40 m room seen from `x`: points on its walls, moving 0.25 m a scan.
fn scan(rng: &mut SplitMix64, k: usize, out: &mut RegisteredScan) {
    out.len = POINTS as u32;
    let x = 0.25 * k as f64;
    for p in out.points[..POINTS].iter_mut() {
        let (a, b) = (rng.range(-20.0, 20.0), rng.range(0.0, 6.0));
        let (px, py) = match rng.next_u64() % 3 {
            0 => (x + a, -20.0),
            1 => (x + a, 20.0),
            _ => (x + 20.0, a),
        };
        p.x = px as f32;
        p.y = py as f32;
        p.z = b as f32;
    }
}

/// The count `RewardState::add_scan` makes, with the hasher `S`.
fn count_with<S: BuildHasher + Default>(
    scan: &RegisteredScan,
    seen: &mut HashSet<[i32; 3], S>,
    in_scan: &mut HashSet<[i32; 3], S>,
) -> usize {
    in_scan.clear();
    for p in scan.points() {
        in_scan.insert([p.x, p.y, p.z].map(|c| (f64::from(c) * 2.0).floor() as i32));
    }
    let new = in_scan.iter().filter(|k| !seen.contains(*k)).count();
    seen.extend(in_scan.iter().copied());
    new
}

fn report(name: &str, mut us: Vec<f64>) {
    us.sort_by(f64::total_cmp);
    println!(
        "{name:<34} p50 {:>8.1} us  p99 {:>8.1} us  ({} scans)",
        percentile(&us, 0.5),
        percentile(&us, 0.99),
        us.len()
    );
}

fn main() {
    let mut rng = SplitMix64::new(3);
    let mut registered: Box<RegisteredScan> = bytemuck::zeroed_box();
    let mut state = RewardState::default();
    let config = RewardConfig::default();
    let (mut fx_seen, mut fx_scan) = (
        HashSet::<[i32; 3], FxBuildHasher>::default(),
        HashSet::default(),
    );
    let (mut sip_seen, mut sip_scan) = (
        HashSet::<[i32; 3], std::hash::RandomState>::default(),
        HashSet::default(),
    );
    let (mut shipped, mut fx, mut sip) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..SCANS {
        scan(&mut rng, k, &mut registered);
        let t = Instant::now();
        state.add_scan(black_box(&registered), config.voxel_m);
        shipped.push(t.elapsed().as_secs_f64() * 1e6);
        black_box(state.take(&config));
        let t = Instant::now();
        let a = count_with(black_box(&registered), &mut fx_seen, &mut fx_scan);
        fx.push(t.elapsed().as_secs_f64() * 1e6);
        let t = Instant::now();
        let b = count_with(black_box(&registered), &mut sip_seen, &mut sip_scan);
        sip.push(t.elapsed().as_secs_f64() * 1e6);
        assert_eq!(a, b, "the hasher changes the time, not the count");
    }
    report("RewardState::add_scan", shipped);
    report("count, FxHash-style", fx);
    report("count, std SipHash", sip);
}
