//! A flight log or bag that is not one: the MCAP reader of `aeos lio`/`aeos replay`
//! (summary, sensor metadata, raw records, and replay's time ordering of them) and of
//! `aeos import-bag` (topics, every message, the import itself) on arbitrary bytes.

use super::file_input;

pub fn run(data: &[u8]) {
    let path = file_input::as_file(data, "mcap");
    if let Ok(log) = aeos_replay::FlightLog::open(&path) {
        let _ = log.summary();
        let _ = log.sensor_model();
        for record in log.raw_records(None).take(10_000) {
            let _ = record;
        }
        let ordered = aeos_replay::TimeOrdered::new(log.raw_records(None), 1_000_000_000);
        for record in ordered.take(10_000) {
            let _ = record;
        }
    }
    if let Ok(bag) = aeos_replay::ros2::Bag::open(&path) {
        let _ = bag.topics();
        let _ = bag.for_each_message(|_| Ok(()));
        let out = path.with_extension("out.mcap");
        let _ = aeos_replay::ros2::import_bag(
            &bag,
            &aeos_replay::ros2::TopicMapping::default(),
            &aeos_types::SensorModel::mid360_tilted(),
            &out,
        );
        let _ = std::fs::remove_file(out);
    }
}
