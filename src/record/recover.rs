//! `silo-dem recover`: rewrites a recording cut off by a kill (its last chunk still open, with
//! the length placeholder u64::MAX, and no summary or footer) into a finished MCAP file, as
//! `mcap recover` and `ros2 bag reindex` do.
//!
//! Every message of the complete chunks (and any message outside chunks) is copied with its
//! channel, sequence and times; schemas and channels keep their ids, metadata (except the
//! rosbag2 record) and attachments are copied. The output gets chunk and message indexes,
//! statistics, a summary and a `rosbag2` metadata record counted afresh. A rosbag2 directory is
//! rewritten into a new directory with its own `metadata.yaml`, so `rosbags` opens it.
//!
//! The chunk open at the cut is lost: its zstd stream is unfinished (and, below zstd's 128 KiB
//! block, mostly still in the compressor), so the bytes after the last complete record are
//! counted as lost, not guessed at. The recorder closes a chunk at least every second, which
//! bounds that loss.
//!
//! Why the recorder does not write so that a cut needs no recovery: what a kill leaves on disk
//! already ends at a complete chunk plus the 53-byte placeholder header of the next one (its
//! data is still in memory), and the default readers (Python `mcap`'s `make_reader`, rosbags)
//! trip first on the missing footer, which they read before anything else. Only a summary and
//! footer rewritten after every chunk, and cut away again before the next, would satisfy them:
//! a summary growing with the chunk count rewritten every second, and still a window while it
//! is written. Recording stays append-only, and this rewrite restores the end.

use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use mcap::{Attachment, Compression, WriteOptions, Writer};
use thiserror::Error;

use super::bag::{bag_file_in, BagInfo, Qos, QosReliability, TopicStat};
use super::report::{mcap_file, ReportError};
use super::RecordError;

#[derive(Debug, Error)]
pub enum RecoverError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not an MCAP file: {reason}")]
    NotMcap { path: PathBuf, reason: String },
    #[error("{path} is the recording being recovered: give another output with -o")]
    SameAsInput { path: PathBuf },
    #[error(transparent)]
    Input(#[from] ReportError),
    #[error(transparent)]
    Write(#[from] RecordError),
}

/// What [`recover`] read and wrote.
#[derive(Clone, Debug, PartialEq)]
pub struct Recovery {
    /// The MCAP file read (the one .mcap of a bag directory).
    pub input: PathBuf,
    /// The finished MCAP file written.
    pub output: PathBuf,
    /// The rosbag2 directory written (when the input was one).
    pub bag_dir: Option<PathBuf>,
    /// (topic, messages recovered), in channel id order.
    pub messages: Vec<(String, u64)>,
    /// Complete chunks read.
    pub chunks: u64,
    pub input_bytes: u64,
    /// Bytes after the last complete record (the chunk open at the cut); 0 for a finished input.
    pub bytes_lost: u64,
    /// Why reading stopped before the end, if it did.
    pub stopped: Option<String>,
}

impl Recovery {
    pub fn total_messages(&self) -> u64 {
        self.messages.iter().map(|m| m.1).sum()
    }
}

impl fmt::Display for Recovery {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "recovered {} messages from {} complete chunks of {} into {}",
            self.total_messages(),
            self.chunks,
            self.input.display(),
            self.bag_dir.as_ref().unwrap_or(&self.output).display()
        )?;
        for (topic, n) in &self.messages {
            writeln!(f, "  {topic}: {n}")?;
        }
        write!(f, "{} of {} bytes lost", self.bytes_lost, self.input_bytes)?;
        match &self.stopped {
            Some(reason) => writeln!(f, " ({reason})"),
            None => writeln!(f),
        }
    }
}

/// Where `recover` writes when no output is given: `IN.recovered.mcap` beside a file `IN.mcap`,
/// `DIR.recovered` beside a bag directory `DIR`.
pub fn default_output(input: &Path) -> PathBuf {
    let name = input
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "recording".to_string());
    if input.is_dir() {
        return input.with_file_name(format!("{name}.recovered"));
    }
    let stem = name.strip_suffix(".mcap").unwrap_or(&name);
    input.with_file_name(format!("{stem}.recovered.mcap"))
}

/// Reads every complete message of `input` (an MCAP file or a rosbag2 directory) and writes a
/// finished recording to `output` (default [`default_output`]): a file for a file, a bag
/// directory for a bag directory. Refuses to write over the input.
pub fn recover(input: &Path, output: Option<&Path>) -> Result<Recovery, RecoverError> {
    let in_file = mcap_file(input)?;
    let out = output.map_or_else(|| default_output(input), Path::to_path_buf);
    refuse_same(input, &out)?;
    refuse_same(&in_file, &out)?;
    let bytes = std::fs::read(&in_file).map_err(|source| RecoverError::Read {
        path: in_file.clone(),
        source,
    })?;
    let (out_file, bag_dir) = if input.is_dir() {
        let file = bag_file_in(&out)?;
        refuse_same(&in_file, &file)?;
        (file, Some(out))
    } else {
        crate::output_path::check_file(&out).map_err(RecordError::from)?;
        (out, None)
    };
    // Written under a temporary name, so a failed recovery leaves no half file under OUT.
    let partial = out_file.with_file_name(format!(
        ".{}.partial",
        out_file.file_name().unwrap_or_default().to_string_lossy()
    ));
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| RecordError::Io { path, source }
    };
    let mut copy = Copy::start(&in_file, &bytes, &partial)?;
    let (recovery, info) = match copy.run().and_then(|()| copy.finish(&out_file)) {
        Ok(done) => done,
        Err(e) => {
            let _ = std::fs::remove_file(&partial);
            return Err(e.into());
        }
    };
    std::fs::rename(&partial, &out_file).map_err(io(&out_file))?;
    if let Some(dir) = &bag_dir {
        let text = info.to_metadata_yaml().map_err(|e| RecordError::Metadata {
            path: dir.clone(),
            message: e.to_string(),
        })?;
        std::fs::write(dir.join("metadata.yaml"), text).map_err(io(dir))?;
    }
    Ok(Recovery {
        bag_dir,
        ..recovery
    })
}

fn refuse_same(input: &Path, out: &Path) -> Result<(), RecoverError> {
    match (input.canonicalize(), out.canonicalize()) {
        (Ok(a), Ok(b)) if a == b => Err(RecoverError::SameAsInput {
            path: out.to_path_buf(),
        }),
        _ => Ok(()),
    }
}

struct ChannelInfo {
    topic: String,
    type_name: String,
    qos: Qos,
    count: u64,
}

/// One pass over the input, writing as it reads.
struct Copy<'a> {
    input: &'a Path,
    bytes: &'a [u8],
    /// Start of the next top-level record.
    offset: usize,
    /// End of the last record copied whole.
    good_end: usize,
    out: PathBuf,
    writer: Writer<BufWriter<File>>,
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, ChannelInfo>,
    ros_distro: Option<String>,
    span: Option<(u64, u64)>,
    chunks: u64,
    finished: bool,
    stopped: Option<String>,
}

impl<'a> Copy<'a> {
    /// Checks the magic and the header record and opens the output with the same profile and
    /// library.
    fn start(input: &'a Path, bytes: &'a [u8], out: &Path) -> Result<Self, RecoverError> {
        let not_mcap = |reason: &str| RecoverError::NotMcap {
            path: input.to_path_buf(),
            reason: reason.to_string(),
        };
        if bytes.len() < mcap::MAGIC.len() || &bytes[..mcap::MAGIC.len()] != mcap::MAGIC {
            return Err(not_mcap("no MCAP magic at its start"));
        }
        let mut offset = mcap::MAGIC.len();
        let header = match next_record(bytes, &mut offset).map(|(op, body)| (op, parse(op, body))) {
            Some((_, Ok(Record::Header(header)))) => header,
            _ => return Err(not_mcap("no header record after the magic")),
        };
        let mcap_err = |source| RecordError::Mcap {
            path: out.to_path_buf(),
            source,
        };
        let file = File::create(out).map_err(|source| RecordError::Io {
            path: out.to_path_buf(),
            source,
        })?;
        let writer = WriteOptions::new()
            .profile(header.profile)
            .library(header.library)
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        Ok(Copy {
            input,
            bytes,
            offset,
            good_end: offset,
            out: out.to_path_buf(),
            writer,
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            ros_distro: None,
            span: None,
            chunks: 0,
            finished: false,
            stopped: None,
        })
    }

    fn mcap_err(&self) -> impl Fn(mcap::McapError) -> RecordError {
        let path = self.out.clone();
        move |source| RecordError::Mcap {
            path: path.clone(),
            source,
        }
    }

    /// Copies top-level records up to the data end, the first incomplete record, or the first
    /// that does not parse (a chunk counts only when all of it decodes).
    fn run(&mut self) -> Result<(), RecordError> {
        while !self.finished {
            let start = self.offset;
            let Some((op, body)) = next_record(self.bytes, &mut self.offset) else {
                if start < self.bytes.len() {
                    self.stopped = Some(format!("record at byte {start} is incomplete"));
                }
                break;
            };
            let record = match parse(op, body) {
                Ok(record) => record,
                Err(e) => {
                    self.stopped = Some(format!("record at byte {start}: {e}"));
                    break;
                }
            };
            if let Record::Chunk { header, data } = record {
                let inner = mcap::read::ChunkReader::new(header, &data)
                    .and_then(|reader| reader.collect::<Result<Vec<_>, _>>());
                match inner {
                    Ok(records) => {
                        for r in records {
                            self.copy(r)?;
                        }
                        self.chunks += 1;
                    }
                    Err(e) => {
                        self.stopped = Some(format!("chunk at byte {start}: {e}"));
                        break;
                    }
                }
            } else {
                self.copy(record)?;
            }
            self.good_end = self.offset;
        }
        Ok(())
    }

    fn copy(&mut self, record: Record<'_>) -> Result<(), RecordError> {
        let err = self.mcap_err();
        match record {
            Record::Schema { header, data } => {
                self.writer
                    .add_schema_with_id(header.id, &header.name, &header.encoding, &data)
                    .map_err(err)?;
                self.schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                self.writer
                    .add_channel_with_id(
                        c.id,
                        c.schema_id,
                        &c.topic,
                        &c.message_encoding,
                        &c.metadata,
                    )
                    .map_err(err)?;
                let qos = c
                    .metadata
                    .get("offered_qos_profiles")
                    .and_then(|text| Qos::from_channel_yaml(text))
                    .unwrap_or_else(|| {
                        log::warn!(
                            "{}: channel {} has no readable offered_qos_profiles; the bag \
                             metadata says reliable, keep last 10",
                            self.input.display(),
                            c.topic
                        );
                        Qos::keep_last(10, QosReliability::Reliable)
                    });
                let type_name = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.entry(c.id).or_insert(ChannelInfo {
                    topic: c.topic,
                    type_name,
                    qos,
                    count: 0,
                });
            }
            Record::Message { header, data } => {
                self.writer
                    .write_to_known_channel(&header, &data)
                    .map_err(err)?;
                if let Some(c) = self.channels.get_mut(&header.channel_id) {
                    c.count += 1;
                }
                let t = header.log_time;
                self.span = Some(self.span.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
            }
            // Counted afresh in finish().
            Record::Metadata(m) if m.name == "rosbag2" => {
                self.ros_distro = m.metadata.get("ROS_DISTRO").cloned();
            }
            Record::Metadata(m) => self.writer.write_metadata(&m).map_err(err)?,
            Record::Attachment { header, data, .. } => self
                .writer
                .attach(&Attachment {
                    log_time: header.log_time,
                    create_time: header.create_time,
                    name: header.name,
                    media_type: header.media_type,
                    data,
                })
                .map_err(err)?,
            Record::DataEnd(_) | Record::Footer(_) => self.finished = true,
            // Indexes, statistics and summary offsets are the writer's to make.
            _ => {}
        }
        Ok(())
    }

    /// Writes the rosbag2 metadata record (for a `ros2` profile), the summary and the footer.
    fn finish(mut self, out_file: &Path) -> Result<(Recovery, BagInfo), RecordError> {
        let err = self.mcap_err();
        let file_name = out_file
            .file_name()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stats: Vec<TopicStat<'_>> = self
            .channels
            .values()
            .map(|c| TopicStat {
                name: &c.topic,
                type_name: &c.type_name,
                qos: c.qos,
                count: c.count,
            })
            .collect();
        let info = BagInfo::new(&file_name, self.span, &stats);
        let distro = self.ros_distro.clone().unwrap_or_else(|| "jazzy".into());
        let record = info
            .to_rosbag2_record(&distro)
            .map_err(|e| RecordError::Metadata {
                path: self.out.clone(),
                message: e.to_string(),
            })?;
        self.writer.write_metadata(&record).map_err(&err)?;
        self.writer.finish().map_err(&err)?;
        let io = |source| RecordError::Io {
            path: self.out.clone(),
            source,
        };
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| io(e.into_error()))?;
        file.sync_all().map_err(io)?;
        let recovery = Recovery {
            input: self.input.to_path_buf(),
            output: out_file.to_path_buf(),
            bag_dir: None,
            messages: self
                .channels
                .values()
                .map(|c| (c.topic.clone(), c.count))
                .collect(),
            chunks: self.chunks,
            input_bytes: self.bytes.len() as u64,
            bytes_lost: if self.finished {
                0
            } else {
                (self.bytes.len() - self.good_end) as u64
            },
            stopped: self.stopped,
        };
        Ok((recovery, info))
    }
}

/// The opcode and body of the top-level record at `*offset`, advancing past it; `None` at the
/// end or when the record runs past the end (the open chunk of a cut recording says u64::MAX).
fn next_record<'a>(bytes: &'a [u8], offset: &mut usize) -> Option<(u8, &'a [u8])> {
    let start = *offset;
    let head = bytes.get(start..start.checked_add(9)?)?;
    let len = usize::try_from(u64::from_le_bytes(head[1..9].try_into().ok()?)).ok()?;
    let body = bytes.get(start + 9..(start + 9).checked_add(len)?)?;
    *offset = start + 9 + len;
    Some((head[0], body))
}

fn parse(op: u8, body: &[u8]) -> mcap::McapResult<Record<'_>> {
    mcap::parse_record(op, body)
}
