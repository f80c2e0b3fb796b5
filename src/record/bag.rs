//! rosbag2 metadata: QoS profiles and `metadata.yaml` (format version 9, the one Jazzy writes,
//! the newest rosbags 0.11 reads). The same [`Qos`] values produce the channel metadata
//! `offered_qos_profiles` string and the list in metadata.yaml, so they cannot differ (rosbags
//! drops the messages of a topic whose two QoS descriptions disagree).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use mcap::records::Metadata;
use serde::{Deserialize, Serialize};

use super::RecordError;

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QosHistory {
    KeepLast,
    KeepAll,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QosReliability {
    Reliable,
    BestEffort,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QosDurability {
    Volatile,
    TransientLocal,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QosLiveliness {
    SystemDefault,
    Automatic,
    ManualByTopic,
    Unknown,
    BestAvailable,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct QosTime {
    pub sec: u64,
    pub nsec: u64,
}

impl QosTime {
    /// RMW_DURATION_INFINITE, as rosbag2 writes it for "no deadline/lifespan/lease".
    pub const INFINITE: QosTime = QosTime {
        sec: 9_223_372_036,
        nsec: 854_775_807,
    };
}

/// The QoS a publisher offers, in rosbag2's v9 YAML layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Qos {
    pub history: QosHistory,
    pub depth: u32,
    pub reliability: QosReliability,
    pub durability: QosDurability,
    pub deadline: QosTime,
    pub lifespan: QosTime,
    pub liveliness: QosLiveliness,
    pub liveliness_lease_duration: QosTime,
    pub avoid_ros_namespace_conventions: bool,
}

impl Qos {
    pub const fn keep_last(depth: u32, reliability: QosReliability) -> Self {
        Qos {
            history: QosHistory::KeepLast,
            depth,
            reliability,
            durability: QosDurability::Volatile,
            deadline: QosTime::INFINITE,
            lifespan: QosTime::INFINITE,
            liveliness: QosLiveliness::Automatic,
            liveliness_lease_duration: QosTime::INFINITE,
            avoid_ros_namespace_conventions: false,
        }
    }

    /// The channel metadata value: the YAML text of the one-element profile list.
    pub fn to_channel_yaml(&self) -> String {
        serde_yaml::to_string(&[self]).unwrap_or_default()
    }

    /// The first profile of a channel's `offered_qos_profiles` text (as [`Qos::to_channel_yaml`]
    /// and rosbag2 write it); `None` when it is not in that layout.
    pub fn from_channel_yaml(text: &str) -> Option<Qos> {
        serde_yaml::from_str::<Vec<Qos>>(text)
            .ok()?
            .into_iter()
            .next()
    }
}

#[derive(Serialize)]
pub struct Nanoseconds {
    pub nanoseconds: u64,
}

#[derive(Serialize)]
pub struct NanosecondsSinceEpoch {
    pub nanoseconds_since_epoch: u64,
}

#[derive(Serialize)]
pub struct TopicMetadata {
    pub name: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub serialization_format: &'static str,
    pub offered_qos_profiles: Vec<Qos>,
    pub type_description_hash: String,
}

#[derive(Serialize)]
pub struct TopicWithCount {
    pub topic_metadata: TopicMetadata,
    pub message_count: u64,
}

#[derive(Serialize)]
pub struct FileInfo {
    pub path: String,
    pub starting_time: NanosecondsSinceEpoch,
    pub duration: Nanoseconds,
    pub message_count: u64,
}

/// The contents of `rosbag2_bagfile_information`.
#[derive(Serialize)]
pub struct BagInfo {
    pub version: u32,
    pub storage_identifier: &'static str,
    pub duration: Nanoseconds,
    pub starting_time: NanosecondsSinceEpoch,
    pub message_count: u64,
    pub topics_with_message_count: Vec<TopicWithCount>,
    pub compression_format: &'static str,
    pub compression_mode: &'static str,
    pub relative_file_paths: Vec<String>,
    pub files: Vec<FileInfo>,
    /// Written as `~`, as rosbag2 does for an empty map.
    pub custom_data: Option<()>,
    pub ros_distro: &'static str,
}

#[derive(Serialize)]
struct BagFile<'a> {
    rosbag2_bagfile_information: &'a BagInfo,
}

/// A topic as the bag metadata sees it.
pub struct TopicStat<'a> {
    pub name: &'a str,
    pub type_name: &'a str,
    pub qos: Qos,
    pub count: u64,
}

impl BagInfo {
    pub const VERSION: u32 = 9;

    /// `first_ns..=last_ns`: log times of the first and last message (None when empty).
    pub fn new(file_name: &str, span: Option<(u64, u64)>, topics: &[TopicStat<'_>]) -> Self {
        let (start, duration) = match span {
            Some((first, last)) => (first, last.saturating_sub(first)),
            None => (0, 0),
        };
        let message_count = topics.iter().map(|t| t.count).sum();
        BagInfo {
            version: Self::VERSION,
            storage_identifier: "mcap",
            duration: Nanoseconds {
                nanoseconds: duration,
            },
            starting_time: NanosecondsSinceEpoch {
                nanoseconds_since_epoch: start,
            },
            message_count,
            topics_with_message_count: topics
                .iter()
                .map(|t| TopicWithCount {
                    topic_metadata: TopicMetadata {
                        name: t.name.to_string(),
                        type_name: t.type_name.to_string(),
                        serialization_format: "cdr",
                        offered_qos_profiles: vec![t.qos],
                        type_description_hash: String::new(),
                    },
                    message_count: t.count,
                })
                .collect(),
            compression_format: "",
            compression_mode: "",
            relative_file_paths: vec![file_name.to_string()],
            files: vec![FileInfo {
                path: file_name.to_string(),
                starting_time: NanosecondsSinceEpoch {
                    nanoseconds_since_epoch: start,
                },
                duration: Nanoseconds {
                    nanoseconds: duration,
                },
                message_count,
            }],
            custom_data: None,
            ros_distro: "jazzy",
        }
    }

    /// The `serialized_metadata` of the MCAP `rosbag2` metadata record (no wrapper key).
    pub fn to_serialized_metadata(&self) -> Result<String, serde_yaml::Error> {
        serde_yaml::to_string(self)
    }

    /// The MCAP metadata record `rosbag2` that rosbag2's MCAP storage writes at the end.
    pub fn to_rosbag2_record(&self, ros_distro: &str) -> Result<Metadata, serde_yaml::Error> {
        Ok(Metadata {
            name: "rosbag2".to_string(),
            metadata: BTreeMap::from([
                (
                    "serialized_metadata".to_string(),
                    self.to_serialized_metadata()?,
                ),
                ("ROS_DISTRO".to_string(), ros_distro.to_string()),
            ]),
        })
    }

    /// The text of `metadata.yaml`.
    pub fn to_metadata_yaml(&self) -> Result<String, serde_yaml::Error> {
        serde_yaml::to_string(&BagFile {
            rosbag2_bagfile_information: self,
        })
    }
}

/// The MCAP file of a new bag directory `dir` (created): `dir/<dir name>_0.mcap`, as the
/// recorder names it.
pub(crate) fn bag_file_in(dir: &Path) -> Result<PathBuf, RecordError> {
    let io = |source| RecordError::Io {
        path: dir.to_path_buf(),
        source,
    };
    crate::output_path::check_dir(dir)?;
    if dir.join("metadata.yaml").exists() {
        return Err(RecordError::BagExists {
            path: dir.to_path_buf(),
        });
    }
    let stem = dir
        .canonicalize()
        .map_err(io)?
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "bag".to_string());
    Ok(dir.join(format!("{stem}_0.mcap")))
}
