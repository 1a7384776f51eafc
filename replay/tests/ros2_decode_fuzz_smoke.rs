//! The smoke run of the `ros2_decode` fuzz target (`fuzz/`; the long runs are cargo-fuzz's):
//! the seeds decode, and 20,000 mutations of them (bytes flipped, cut, lengths and counts set
//! to extremes) all return without a panic or a read past the buffer. The whole committed
//! corpus is replayed by `tests/fuzz_corpora.rs`.

use std::path::Path;

use aeos_replay::ros2::decode_untrusted;

const CORPUS: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../fuzz/corpus/ros2_decode");

fn corpus() -> Vec<(String, Vec<u8>)> {
    let mut seeds: Vec<(String, Vec<u8>)> = std::fs::read_dir(Path::new(CORPUS))
        .expect("the seed corpus")
        .map(|e| {
            let path = e.expect("an entry").path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            (name, std::fs::read(&path).expect("a seed"))
        })
        .collect();
    seeds.sort();
    seeds
}

fn seeds() -> Vec<(String, Vec<u8>)> {
    corpus()
        .into_iter()
        .filter(|(name, _)| name.starts_with("seed-"))
        .collect()
}

#[test]
fn every_seed_decodes_as_a_message() {
    let seeds = seeds();
    assert_eq!(seeds.len(), 7);
    for (name, data) in &seeds {
        let decoded = decode_untrusted(data);
        if name.contains("pointcloud2") {
            assert!(decoded >= 8, "{name}: {decoded}");
        } else {
            assert!(decoded >= 1, "{name}: {decoded}");
        }
    }
}

#[test]
fn mutated_messages_never_panic() {
    let seeds = seeds();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    for _ in 0..20_000 {
        let (_, seed) = &seeds[next() as usize % seeds.len()];
        let mut data = seed.clone();
        for _ in 0..1 + next() % 4 {
            let at = next() as usize % data.len().max(1);
            match next() % 4 {
                0 if !data.is_empty() => data[at] = next() as u8,
                1 => data.truncate(at),
                // A length or count field set to an extreme value.
                2 if at + 4 <= data.len() => {
                    let v = [u32::MAX, 0x8000_0000, 0xFFFF, 0][next() as usize % 4];
                    data[at..at + 4].copy_from_slice(&v.to_le_bytes());
                }
                _ => data.extend_from_slice(&next().to_le_bytes()),
            }
        }
        decode_untrusted(&data);
    }
}
