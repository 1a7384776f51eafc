//! `docs/foxglove-layout.json` fits the flight logs: every topic it shows is in the log of an
//! `aeos fly` (the panorama and raw scans in logs that record them), and each field its plots
//! read is a number (or, for the uncertainty profile, an array of numbers) in those messages.

mod common;

use std::collections::BTreeSet;
use std::time::Duration;

use aeos_bus::Delivery;
use common::*;

const LAYOUT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/docs/foxglove-layout.json");
/// Shown by the layout, recorded only when asked (`aeos record --topics map/panorama,...`).
const OPTIONAL: [&str; 2] = ["foxglove/map/panorama", "foxglove/lidar/scan"];

#[test]
fn every_panel_of_the_layout_has_its_data_in_a_flight_log() {
    let layout: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(LAYOUT).expect("the layout")).expect("JSON");
    let mut topics = BTreeSet::new();
    let mut plotted = Vec::new();
    for (id, panel) in layout["configById"].as_object().expect("panels") {
        if id.starts_with("3D!") {
            topics.extend(
                panel["topics"]
                    .as_object()
                    .expect("3D topics")
                    .keys()
                    .cloned(),
            );
        }
        if let Some(t) = panel["imageMode"]["imageTopic"].as_str() {
            topics.insert(t.to_string());
        }
        for path in panel["paths"].as_array().into_iter().flatten() {
            let value = path["value"].as_str().expect("a message path");
            let (topic, field) = value.split_once('.').expect("topic.field");
            topics.insert(topic.to_string());
            plotted.push((topic.to_string(), field.to_string()));
        }
    }
    assert!(topics.len() >= 7, "{topics:?}");

    let dir = temp_dir();
    let out = dir.path().join("fly");
    let domain = Domain::new("layout", Delivery::Realtime);
    let (code, stdout, stderr) = run_aeos(
        &domain,
        &[
            "fly",
            "--lockstep",
            "--duration",
            "3",
            "--out",
            path_str(&out),
        ],
        Duration::from_secs(300),
    );
    assert_eq!(code, 0, "{stdout}\n{stderr}");
    let log = out.join("flight.mcap");
    let bag = aeos_replay::ros2::Bag::open(&log).expect("open");
    let in_log: BTreeSet<String> = bag
        .topics()
        .expect("topics")
        .into_iter()
        .map(|t| t.name)
        .collect();
    for topic in &topics {
        if !OPTIONAL.contains(&topic.as_str()) {
            assert!(
                in_log.contains(topic),
                "{topic} is not in the log ({in_log:?})"
            );
        }
    }
    for (topic, field) in &plotted {
        let mut first = None;
        bag.for_each_message(|m| {
            if first.is_none() && m.topic == topic {
                first = Some(m.data.to_vec());
            }
            Ok(())
        })
        .expect("readable");
        let data = first.unwrap_or_else(|| panic!("no message on {topic}"));
        let json: serde_json::Value =
            serde_json::from_slice(&data).unwrap_or_else(|e| panic!("{topic}: {e}"));
        let value = &json[field.as_str()];
        let numeric = value.is_number()
            || value
                .as_array()
                .is_some_and(|a| !a.is_empty() && a.iter().all(|v| v.is_number()));
        assert!(numeric, "{topic}.{field} is {value} in {json}");
    }
}
