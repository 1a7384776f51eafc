//! rosbag2's `metadata.yaml`: read for the files of a bag directory, written beside an
//! exported bag so that `ros2 bag info`, rosbags and evo open the directory.

use yaml_rust2::{Yaml, YamlLoader};

/// The files a bag's metadata lists (`relative_file_paths`), after checking its storage.
pub fn relative_files(text: &str) -> Result<Vec<String>, String> {
    let docs = YamlLoader::load_from_str(text).map_err(|e| e.to_string())?;
    let info = docs
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .filter(|i| !i.is_badvalue())
        .ok_or("no rosbag2_bagfile_information")?;
    let storage = info["storage_identifier"].as_str().unwrap_or("");
    if storage != "mcap" && storage != "sqlite3" {
        return Err(format!(
            "storage_identifier {storage:?} is not mcap (or sqlite3)"
        ));
    }
    let compression = info["compression_mode"].as_str().unwrap_or("");
    if !compression.is_empty() && compression != "MESSAGE" {
        return Err(format!(
            "compression_mode {compression:?}: files compressed whole are not read; \
             decompress them first (`ros2 bag decompress`)"
        ));
    }
    let files: Vec<String> = match &info["relative_file_paths"] {
        Yaml::Array(files) => files
            .iter()
            .filter_map(|f| f.as_str().map(str::to_string))
            .collect(),
        _ => return Err("no relative_file_paths".into()),
    };
    if files.is_empty() {
        return Err("relative_file_paths is empty".into());
    }
    Ok(files)
}

/// One topic of an exported bag.
pub struct TopicEntry<'a> {
    pub name: &'a str,
    pub msgtype: &'a str,
    pub messages: u64,
}

/// The metadata of a one-file MCAP bag (rosbag2 metadata version 5).
pub fn write(file: &str, start_ns: u64, end_ns: u64, topics: &[TopicEntry<'_>]) -> String {
    let total: u64 = topics.iter().map(|t| t.messages).sum();
    let duration = end_ns.saturating_sub(start_ns);
    let mut out =
        String::from("rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: mcap\n");
    out += &format!(
        "  duration:\n    nanoseconds: {duration}\n  starting_time:\n    nanoseconds_since_epoch: {start_ns}\n  message_count: {total}\n  topics_with_message_count:\n"
    );
    for t in topics {
        out += &format!(
            "    - topic_metadata:\n        name: {}\n        type: {}\n        serialization_format: cdr\n        offered_qos_profiles: \"\"\n      message_count: {}\n",
            t.name, t.msgtype, t.messages
        );
    }
    out += &format!(
        "  compression_format: \"\"\n  compression_mode: \"\"\n  relative_file_paths:\n    - {file}\n  files:\n    - path: {file}\n      starting_time:\n        nanoseconds_since_epoch: {start_ns}\n      duration:\n        nanoseconds: {duration}\n      message_count: {total}\n"
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_metadata_reads_back() {
        let text = write(
            "flight_0.mcap",
            5,
            10,
            &[TopicEntry {
                name: "/odom",
                msgtype: "nav_msgs/msg/Odometry",
                messages: 3,
            }],
        );
        assert_eq!(relative_files(&text).unwrap(), vec!["flight_0.mcap"]);
        assert!(relative_files("a: 1").is_err());
        assert!(
            relative_files(&text.replace("storage_identifier: mcap", "storage_identifier: x"))
                .is_err()
        );
    }
}
