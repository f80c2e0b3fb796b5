//! MCAP recording of what the node publishes, readable as a rosbag2 recording.
//!
//! Times: `log_time` is the wall time of publication (ns since the Unix epoch), as rosbag2
//! records it; `publish_time` and the header stamps are simulation time.
//!
//! The writer runs on its own thread. The solver side only converts and hands over through a
//! bounded channel with `try_send`: when the writer lags the message is dropped and counted,
//! never waited for. Chunks are closed after at most `chunk_max_bytes` of uncompressed
//! records or `chunk_max_duration` of log (wall) time, so a kill -9 loses at most one chunk;
//! [`recover`] rewrites such a cut file into a finished one.

pub mod bag;
pub mod recover;
pub mod report;
pub mod run;
mod writer;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::mpsc::{self, SyncSender, TrySendError};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use thiserror::Error;

pub use bag::{Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime};
pub use run::{stop_on_signals, RunRecordOptions, RunRecorder, RunTap, DEFAULT_NODE};

use crate::msg::{
    Clock, DischargeRate, Header, InsertState, MsgError, ParameterEvent, PointCloud2, RosMessage,
    Time, WallPressure, CDR_LE_HEADER, FRAME_ID,
};
use crate::snapshot::Telemetry;

#[derive(Debug, Error)]
pub enum RecordError {
    #[error("recording {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("recording {path}: MCAP: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("recording {path}: cannot write bag metadata: {message}")]
    Metadata { path: PathBuf, message: String },
    #[error("bag directory {path} already holds a recording (metadata.yaml exists)")]
    BagExists { path: PathBuf },
    #[error("invalid recording options: {0}")]
    Options(String),
    #[error("the recorder thread of {path} panicked")]
    ThreadPanicked { path: PathBuf },
    #[error(transparent)]
    Msg(#[from] MsgError),
    #[error(transparent)]
    OutputPath(#[from] crate::output_path::OutputPathError),
}

/// The topics the recorder knows (which of them are recorded is set in [`RecordOptions`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Topic {
    WallPressure,
    DischargeRate,
    Insert,
    Clock,
    ParameterEvents,
    Particles,
}

impl Topic {
    pub const ALL: [Topic; 6] = [
        Topic::WallPressure,
        Topic::DischargeRate,
        Topic::Insert,
        Topic::Clock,
        Topic::ParameterEvents,
        Topic::Particles,
    ];
    const COUNT: usize = 6;

    fn index(self) -> usize {
        self as usize
    }

    pub fn type_name(self) -> &'static str {
        match self {
            Topic::WallPressure => WallPressure::type_name(),
            Topic::DischargeRate => DischargeRate::type_name(),
            Topic::Insert => InsertState::type_name(),
            Topic::Clock => Clock::type_name(),
            Topic::ParameterEvents => ParameterEvent::type_name(),
            Topic::Particles => PointCloud2::type_name(),
        }
    }

    pub fn schema_text(self) -> String {
        match self {
            Topic::WallPressure => WallPressure::schema_text(),
            Topic::DischargeRate => DischargeRate::schema_text(),
            Topic::Insert => InsertState::schema_text(),
            Topic::Clock => Clock::schema_text(),
            Topic::ParameterEvents => ParameterEvent::schema_text(),
            Topic::Particles => PointCloud2::schema_text(),
        }
    }

    /// Name relative to the node (`~/name`), or absolute for the global topics.
    fn default_name(self, node_fqn: &str) -> String {
        let node = node_fqn.trim_end_matches('/');
        match self {
            Topic::WallPressure => format!("{node}/wall_pressure"),
            Topic::DischargeRate => format!("{node}/discharge_rate"),
            Topic::Insert => format!("{node}/insert"),
            Topic::Particles => format!("{node}/particles"),
            Topic::Clock => "/clock".to_string(),
            Topic::ParameterEvents => "/parameter_events".to_string(),
        }
    }

    /// QoS the node's publishers use (rclcpp defaults for each kind of topic).
    pub fn default_qos(self) -> Qos {
        match self {
            Topic::WallPressure | Topic::DischargeRate | Topic::Insert => {
                Qos::keep_last(10, QosReliability::Reliable)
            }
            // rclcpp::ClockQoS.
            Topic::Clock => Qos::keep_last(1, QosReliability::BestEffort),
            // rmw_qos_profile_parameter_events.
            Topic::ParameterEvents => Qos::keep_last(1000, QosReliability::Reliable),
            // rclcpp::SensorDataQoS.
            Topic::Particles => Qos::keep_last(5, QosReliability::BestEffort),
        }
    }
}

/// One recorded topic: which, under which fully qualified name, with which offered QoS.
#[derive(Clone, Debug, PartialEq)]
pub struct TopicSpec {
    pub topic: Topic,
    pub name: String,
    pub qos: Qos,
}

#[derive(Clone, Debug)]
pub struct RecordOptions {
    pub topics: Vec<TopicSpec>,
    /// Messages the channel holds before `try_send` starts dropping.
    pub queue_capacity: usize,
    /// Upper bound of a chunk's uncompressed records (a single larger message gets a chunk of its own).
    pub chunk_max_bytes: u64,
    /// Upper bound of the log-time span of a chunk, and of how long a chunk stays open.
    pub chunk_max_duration: Duration,
    /// zstd level; 0 = zstd's default (3).
    pub compression_level: u32,
}

impl RecordOptions {
    /// The default topic set (all but the particle cloud) of the node `node_fqn`, e.g. `/silo_dem`
    /// or `/plant1/silo_a`.
    pub fn for_node(node_fqn: &str) -> Self {
        let topics = [
            Topic::WallPressure,
            Topic::DischargeRate,
            Topic::Insert,
            Topic::Clock,
            Topic::ParameterEvents,
        ]
        .into_iter()
        .map(|topic| TopicSpec {
            topic,
            name: topic.default_name(node_fqn),
            qos: topic.default_qos(),
        })
        .collect();
        RecordOptions {
            topics,
            queue_capacity: 4096,
            chunk_max_bytes: 1024 * 1024,
            chunk_max_duration: Duration::from_secs(1),
            compression_level: 0,
        }
    }

    /// Adds the particle cloud `node_fqn/particles`.
    pub fn with_particles(mut self, node_fqn: &str) -> Self {
        self.topics.retain(|t| t.topic != Topic::Particles);
        let topic = Topic::Particles;
        self.topics.push(TopicSpec {
            topic,
            name: topic.default_name(node_fqn),
            qos: topic.default_qos(),
        });
        self
    }

    fn validate(&self) -> Result<(), RecordError> {
        if self.queue_capacity == 0 {
            return Err(RecordError::Options(
                "queue_capacity must be at least 1".into(),
            ));
        }
        if self.chunk_max_bytes == 0 || self.chunk_max_duration.is_zero() {
            return Err(RecordError::Options("chunk bounds must be positive".into()));
        }
        for (i, t) in self.topics.iter().enumerate() {
            if !t.name.starts_with('/') || t.name.len() < 2 || t.name.ends_with('/') {
                return Err(RecordError::Options(format!(
                    "topic name '{}' is not a fully qualified ROS name",
                    t.name
                )));
            }
            if self.topics[..i]
                .iter()
                .any(|u| u.topic == t.topic || u.name == t.name)
            {
                return Err(RecordError::Options(format!(
                    "topic '{}' is listed twice",
                    t.name
                )));
            }
        }
        Ok(())
    }
}

/// What is recorded: a typed message (serialised on the writer thread) or ready CDR bytes.
#[derive(Clone, Debug)]
pub enum Payload {
    WallPressure(WallPressure),
    DischargeRate(DischargeRate),
    Insert(InsertState),
    Clock(Clock),
    ParameterEvent(ParameterEvent),
    Particles(PointCloud2),
    /// Already serialised, starting with the encapsulation header `00 01 00 00`.
    Cdr(Vec<u8>),
}

/// One message for the recorder.
#[derive(Clone, Debug)]
pub struct Record {
    pub topic: Topic,
    /// Wall time of publication, ns since the Unix epoch.
    pub log_time_ns: u64,
    /// Simulation time, ns.
    pub publish_time_ns: u64,
    pub payload: Payload,
}

pub(crate) enum Item {
    Msg(Record),
    Finish,
}

/// Wall-clock now as ns since the Unix epoch (0 if the clock is before 1970).
pub fn wall_time_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

/// Simulation seconds to ns, saturating and clamping bad input to 0.
pub fn sim_time_ns(t: f64) -> u64 {
    Time::from_secs_f64(t).as_nanos()
}

#[derive(Debug, Default)]
pub(crate) struct Counters {
    pub(crate) dropped: AtomicU64,
    pub(crate) written: AtomicU64,
    /// Messages queued, and taken off the queue by the writer: their difference is the depth.
    pub(crate) queued: AtomicU64,
    pub(crate) taken: AtomicU64,
    /// Size of the file as of the last chunk put on disk.
    pub(crate) file_bytes: AtomicU64,
}

/// A recorder's counters as it runs (for `/diagnostics`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RecorderStats {
    /// Messages waiting for the writer.
    pub queue_depth: u64,
    pub queue_capacity: u64,
    /// Bytes of the file on disk (as of the last chunk written).
    pub bytes_written: u64,
    pub dropped: u64,
}

/// The solver-side sink. Cheap to clone; never blocks.
#[derive(Clone)]
pub struct RecordSender {
    tx: SyncSender<Item>,
    enabled: [bool; Topic::COUNT],
    counters: Arc<Counters>,
    capacity: usize,
}

impl RecordSender {
    pub fn is_enabled(&self, topic: Topic) -> bool {
        self.enabled[topic.index()]
    }

    /// Hands a message to the writer. Returns false when it was dropped (queue full or recorder
    /// stopped; counted) or its topic is not recorded (not counted).
    pub fn try_send(&self, record: Record) -> bool {
        if !self.is_enabled(record.topic) {
            return false;
        }
        match self.tx.try_send(Item::Msg(record)) {
            Ok(()) => {
                self.counters.queued.fetch_add(1, Ordering::Relaxed);
                true
            }
            Err(TrySendError::Full(_)) | Err(TrySendError::Disconnected(_)) => {
                self.counters.dropped.fetch_add(1, Ordering::Relaxed);
                false
            }
        }
    }

    fn send_msg(
        &self,
        topic: Topic,
        t: &Telemetry,
        log_time_ns: u64,
        make: impl FnOnce() -> Payload,
    ) -> bool {
        self.is_enabled(topic)
            && self.try_send(Record {
                topic,
                log_time_ns,
                publish_time_ns: sim_time_ns(t.sim_time_s),
                payload: make(),
            })
    }

    /// Records the three telemetry topics of one output interval; returns how many were queued.
    pub fn send_telemetry(&self, t: &Telemetry, log_time_ns: u64) -> usize {
        [
            self.send_msg(Topic::WallPressure, t, log_time_ns, || {
                Payload::WallPressure(t.into())
            }),
            self.send_msg(Topic::DischargeRate, t, log_time_ns, || {
                Payload::DischargeRate(t.into())
            }),
            self.send_msg(Topic::Insert, t, log_time_ns, || Payload::Insert(t.into())),
        ]
        .iter()
        .filter(|&&ok| ok)
        .count()
    }

    pub fn send_clock(&self, sim_time_s: f64, log_time_ns: u64) -> bool {
        let clock = Time::from_secs_f64(sim_time_s);
        self.try_send(Record {
            topic: Topic::Clock,
            log_time_ns,
            publish_time_ns: clock.as_nanos(),
            payload: Payload::Clock(Clock { clock }),
        })
    }

    pub fn send_parameter_event(&self, event: ParameterEvent, log_time_ns: u64) -> bool {
        self.try_send(Record {
            topic: Topic::ParameterEvents,
            log_time_ns,
            publish_time_ns: event.stamp.as_nanos(),
            payload: Payload::ParameterEvent(event),
        })
    }

    /// Builds and records the particle cloud (positions in m, speeds in m/s, colour layers).
    pub fn send_particles(
        &self,
        sim_time_s: f64,
        positions: &[[f64; 3]],
        speeds: &[f64],
        layers: &[u32],
        log_time_ns: u64,
    ) -> Result<bool, MsgError> {
        if !self.is_enabled(Topic::Particles) {
            return Ok(false);
        }
        let stamp = Time::from_secs_f64(sim_time_s);
        let header = Header {
            stamp,
            frame_id: FRAME_ID.to_string(),
        };
        let cloud = PointCloud2::from_particles(header, positions, speeds, layers)?;
        Ok(self.try_send(Record {
            topic: Topic::Particles,
            log_time_ns,
            publish_time_ns: stamp.as_nanos(),
            payload: Payload::Particles(cloud),
        }))
    }

    /// Messages dropped so far because the writer lagged or had stopped.
    pub fn dropped(&self) -> u64 {
        self.counters.dropped.load(Ordering::Relaxed)
    }

    pub fn stats(&self) -> RecorderStats {
        let c = &self.counters;
        // Taken is read first: a message taken between the two loads cannot make it exceed queued.
        let taken = c.taken.load(Ordering::Relaxed);
        RecorderStats {
            queue_depth: c.queued.load(Ordering::Relaxed).saturating_sub(taken),
            queue_capacity: self.capacity as u64,
            bytes_written: c.file_bytes.load(Ordering::Relaxed),
            dropped: self.dropped(),
        }
    }
}

/// Per-topic outcome of a recording.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RecordSummary {
    /// (topic name, messages written).
    pub messages: Vec<(String, u64)>,
    pub dropped: u64,
    /// Messages refused by the writer (payload not CDR, encoding failure).
    pub invalid: u64,
    pub chunks: u64,
    pub bytes: u64,
}

/// A running recorder. `finish()` (or drop) writes the summary and index and closes the file.
pub struct RecorderHandle {
    tx: Option<SyncSender<Item>>,
    sender: RecordSender,
    thread: Option<JoinHandle<Result<RecordSummary, RecordError>>>,
    path: PathBuf,
}

pub struct Recorder;

impl Recorder {
    /// Starts recording into the MCAP file `path` (created or truncated).
    pub fn start(
        path: impl AsRef<Path>,
        options: RecordOptions,
    ) -> Result<RecorderHandle, RecordError> {
        crate::output_path::check_file(path.as_ref())?;
        Self::spawn(path.as_ref().to_path_buf(), None, options)
    }

    /// Starts recording a rosbag2 directory: `dir/<dir name>_0.mcap` and `dir/metadata.yaml`
    /// (rewritten after every chunk, so it matches what a kill -9 leaves readable).
    pub fn start_bag(
        dir: impl AsRef<Path>,
        options: RecordOptions,
    ) -> Result<RecorderHandle, RecordError> {
        let dir = dir.as_ref().to_path_buf();
        let file = bag::bag_file_in(&dir)?;
        Self::spawn(file, Some(dir), options)
    }

    fn spawn(
        path: PathBuf,
        bag_dir: Option<PathBuf>,
        options: RecordOptions,
    ) -> Result<RecorderHandle, RecordError> {
        options.validate()?;
        let (tx, rx) = mpsc::sync_channel(options.queue_capacity);
        let counters = Arc::new(Counters::default());
        let mut enabled = [false; Topic::COUNT];
        for t in &options.topics {
            enabled[t.topic.index()] = true;
        }
        // Open the file and write header, schemas and channels here, so that errors reach the caller.
        let state = writer::WriterState::open(&path, bag_dir, &options, counters.clone())?;
        let thread = std::thread::Builder::new()
            .name("mcap-recorder".into())
            .spawn(move || state.run(rx))
            .map_err(|source| RecordError::Io {
                path: path.clone(),
                source,
            })?;
        Ok(RecorderHandle {
            tx: Some(tx.clone()),
            sender: RecordSender {
                tx,
                enabled,
                counters,
                capacity: options.queue_capacity,
            },
            thread: Some(thread),
            path,
        })
    }
}

impl RecorderHandle {
    pub fn sender(&self) -> RecordSender {
        self.sender.clone()
    }

    /// The MCAP file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Writes what is queued, then the summary and index, and closes the file. Messages sent
    /// afterwards are dropped and counted.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        self.finish_inner()
    }

    fn finish_inner(&mut self) -> Result<RecordSummary, RecordError> {
        let Some(thread) = self.thread.take() else {
            return Ok(RecordSummary::default());
        };
        if let Some(tx) = self.tx.take() {
            // Blocking is fine here: this is the shutdown path, not the solver, and the writer
            // keeps draining. If the thread already ended, the send fails and join reports why.
            let _ = tx.send(Item::Finish);
        }
        let mut summary = thread.join().map_err(|_| RecordError::ThreadPanicked {
            path: self.path.clone(),
        })??;
        summary.dropped = self.sender.dropped();
        Ok(summary)
    }
}

impl Drop for RecorderHandle {
    fn drop(&mut self) {
        if let Err(e) = self.finish_inner() {
            log::error!("{e}");
        }
    }
}

/// Checks a pre-serialised payload, so a malformed one is refused rather than recorded.
fn is_cdr_le(payload: &[u8]) -> bool {
    payload.len() >= 4 && payload[..4] == CDR_LE_HEADER
}
