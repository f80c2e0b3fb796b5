//! `silo-dem report`: reads a recording back (the `mcap` crate's streaming reader, CDR decoded
//! into the [`crate::msg`] types) and turns it into figures and a CSV table.
//!
//! A recording cut off by a kill is read up to its last complete chunk: the reader stops at the
//! first error and the report says where ([`Recording::stopped`]).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::msg::{
    decode_cdr, DischargeRate, FlowControl, InsertState, MsgError, ParameterEvent, ParameterType,
    RosMessage, WallPressure,
};
use crate::report::{Canvas, LineChart};

#[derive(Debug, Error)]
pub enum ReportError {
    #[error("cannot read {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path} is not an MCAP file: {source}")]
    NotMcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    #[error("cannot write {path}: {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
}

/// A message with the two times of the recording: log time (wall clock of publication, ns
/// since the epoch) and the header stamp (simulation time, s).
#[derive(Clone, Debug, PartialEq)]
pub struct Stamped<T> {
    pub log_time_ns: u64,
    pub sim_time_s: f64,
    pub msg: T,
}

/// What a recording holds, per kind of message (found by schema name, so any node name works).
#[derive(Clone, Debug, Default)]
pub struct Recording {
    pub wall_pressure: Vec<Stamped<WallPressure>>,
    pub discharge: Vec<Stamped<DischargeRate>>,
    pub insert: Vec<Stamped<InsertState>>,
    pub parameter_events: Vec<Stamped<ParameterEvent>>,
    /// The flow controller's `~/flow_control` (examples/flow_controller.rs --record).
    pub flow_control: Vec<Stamped<FlowControl>>,
    /// Messages read per topic name (every topic, decoded or not).
    pub counts: BTreeMap<String, u64>,
    /// Messages of a known type that did not decode.
    pub undecodable: u64,
    /// Where reading stopped early (a truncated file), or `None` when the file was read to its end.
    pub stopped: Option<String>,
}

impl Recording {
    pub fn total_messages(&self) -> u64 {
        self.counts.values().sum()
    }
}

fn secs(t: crate::msg::Time) -> f64 {
    t.sec as f64 + 1e-9 * t.nanosec as f64
}

/// The MCAP file of `path`: itself, or the one .mcap file of a rosbag2 directory.
pub fn mcap_file(path: &Path) -> Result<PathBuf, ReportError> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let read = |source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    };
    let mut files: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(read)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e == "mcap"))
        .collect();
    files.sort();
    match files.len() {
        1 => Ok(files.remove(0)),
        n => Err(read(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!("a bag directory with one .mcap file was expected, found {n}"),
        ))),
    }
}

/// Reads every message of `path` (an MCAP file or a rosbag2 directory) in file order,
/// tolerating a cut-off end.
pub fn read_recording(path: &Path) -> Result<Recording, ReportError> {
    let path = &mcap_file(path)?;
    let bytes = std::fs::read(path).map_err(|source| ReportError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|source| ReportError::NotMcap {
            path: path.to_path_buf(),
            source,
        })?;
    let mut rec = Recording::default();
    for item in stream {
        let message = match item {
            Ok(m) => m,
            Err(e) => {
                log::warn!(
                    "{}: reading stopped after {} messages: {e} (a recording cut off before it was finished?)",
                    path.display(),
                    rec.total_messages()
                );
                rec.stopped = Some(e.to_string());
                break;
            }
        };
        let channel = &message.channel;
        *rec.counts.entry(channel.topic.clone()).or_default() += 1;
        let Some(schema) = &channel.schema else {
            continue;
        };
        let log_time_ns = message.log_time;
        let data = &message.data;
        let ok = match schema.name.as_str() {
            n if n == WallPressure::type_name() => decode_into(
                data,
                log_time_ns,
                |m: &WallPressure| secs(m.header.stamp),
                &mut rec.wall_pressure,
            ),
            n if n == DischargeRate::type_name() => decode_into(
                data,
                log_time_ns,
                |m: &DischargeRate| secs(m.header.stamp),
                &mut rec.discharge,
            ),
            n if n == InsertState::type_name() => decode_into(
                data,
                log_time_ns,
                |m: &InsertState| secs(m.header.stamp),
                &mut rec.insert,
            ),
            n if n == ParameterEvent::type_name() => decode_into(
                data,
                log_time_ns,
                |m: &ParameterEvent| secs(m.stamp),
                &mut rec.parameter_events,
            ),
            n if n == FlowControl::type_name() => decode_into(
                data,
                log_time_ns,
                |m: &FlowControl| secs(m.header.stamp),
                &mut rec.flow_control,
            ),
            _ => Ok(()),
        };
        if let Err(e) = ok {
            if rec.undecodable == 0 {
                log::warn!("{}: {e}", path.display());
            }
            rec.undecodable += 1;
        }
    }
    Ok(rec)
}

fn decode_into<T: RosMessage + serde::de::DeserializeOwned>(
    data: &[u8],
    log_time_ns: u64,
    stamp: impl Fn(&T) -> f64,
    out: &mut Vec<Stamped<T>>,
) -> Result<(), MsgError> {
    let msg: T = decode_cdr(data)?;
    out.push(Stamped {
        log_time_ns,
        sim_time_s: stamp(&msg),
        msg,
    });
    Ok(())
}

/// The files a report wrote.
#[derive(Clone, Debug, Default)]
pub struct ReportFiles {
    pub figures: Vec<PathBuf>,
    pub csv: PathBuf,
    /// Rows of the CSV (one per wall_pressure message).
    pub rows: usize,
}

/// Writes the figures and `telemetry.csv` of `rec` into `dir`.
pub fn write_report(rec: &Recording, dir: &Path) -> Result<ReportFiles, ReportError> {
    let werr = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ReportError::Write { path, source }
    };
    std::fs::create_dir_all(dir).map_err(werr(dir))?;
    let mut files = ReportFiles::default();
    let changes = change_times(rec);

    // Pressure per segment over time: left wall, right wall, their mean.
    let times: Vec<f64> = rec.wall_pressure.iter().map(|m| m.sim_time_s).collect();
    let segments = rec
        .wall_pressure
        .iter()
        .map(|m| {
            m.msg
                .left_pressure_pa
                .len()
                .min(m.msg.right_pressure_pa.len())
        })
        .min()
        .unwrap_or(0);
    let panels: Vec<LineChart> = [
        ("left wall", 0),
        ("right wall", 1),
        ("mean of both walls", 2),
    ]
    .iter()
    .map(|&(label, side)| {
        let mut chart = LineChart::new(
            &format!("normal pressure per hopper segment, {label} (s1 at the outlet)"),
            "simulation time (s)",
            "pressure (Pa)",
        );
        for k in 0..segments {
            let y: Vec<f64> = rec
                .wall_pressure
                .iter()
                .map(|m| {
                    let (l, r) = (m.msg.left_pressure_pa[k], m.msg.right_pressure_pa[k]);
                    [l, r, 0.5 * (l + r)][side]
                })
                .collect();
            chart.series(&format!("s{}", k + 1), &times, &y);
        }
        chart.size(900, 420);
        chart
    })
    .collect();
    files
        .figures
        .push(save_stack(dir, "pressure_segments.png", &panels)?);

    // Discharge rate and counts over time.
    let t: Vec<f64> = rec.discharge.iter().map(|m| m.sim_time_s).collect();
    let pick = |f: &dyn Fn(&DischargeRate) -> f64| -> Vec<f64> {
        rec.discharge.iter().map(|m| f(&m.msg)).collect()
    };
    let mut rate = LineChart::new("discharge rate", "simulation time (s)", "particles/s");
    rate.series("particles/s", &t, &pick(&|d| d.particles_per_s));
    with_markers(&mut rate, &changes, &pick(&|d| d.particles_per_s));
    rate.size(900, 360);
    let mut mass = LineChart::new("mass discharge rate", "simulation time (s)", "kg/s");
    mass.series("kg/s", &t, &pick(&|d| d.mass_kg_per_s));
    mass.size(900, 300);
    let mut count = LineChart::new("particles", "simulation time (s)", "particles");
    count.series("discharged", &t, &pick(&|d| d.cumulative_particles as f64));
    count.series("in the silo", &t, &pick(&|d| d.particles_in_silo as f64));
    count.size(900, 300);
    files
        .figures
        .push(save_stack(dir, "discharge_rate.png", &[rate, mass, count])?);

    // Insert: target and current shape, motion, force, with the parameter changes marked.
    let t: Vec<f64> = rec.insert.iter().map(|m| m.sim_time_s).collect();
    let pick = |f: &dyn Fn(&InsertState) -> f64| -> Vec<f64> {
        rec.insert.iter().map(|m| f(&m.msg)).collect()
    };
    // Targets and flags change at an instant: drawn as steps.
    let panel = |title: &str, unit: &str, series: &[(&str, Vec<f64>)]| {
        let mut chart = LineChart::new(title, "simulation time (s)", unit);
        for (name, y) in series {
            if *name == "current" || name.len() == 1 {
                chart.series(name, &t, y);
            } else {
                let (x, y) = staircase(&t, y);
                chart.series(name, &x, &y);
            }
        }
        let all: Vec<f64> = series.iter().flat_map(|s| s.1.iter().copied()).collect();
        with_markers(&mut chart, &changes, &all);
        chart.size(900, 280);
        chart
    };
    let insert_panels = [
        panel(
            "insert vertex angle",
            "deg",
            &[
                ("target", pick(&|i| i.target_vertex_angle_deg)),
                ("current", pick(&|i| i.vertex_angle_deg)),
            ],
        ),
        panel(
            "insert height above the orifice",
            "mm",
            &[
                ("target", pick(&|i| 1e3 * i.target_height_above_orifice_m)),
                ("current", pick(&|i| 1e3 * i.height_above_orifice_m)),
            ],
        ),
        panel(
            "insert moving (1) / enabled (1)",
            "flag",
            &[
                ("moving", pick(&|i| f64::from(u8::from(i.moving)))),
                ("enabled", pick(&|i| f64::from(u8::from(i.enabled)))),
            ],
        ),
        panel(
            "force of the particles on the insert",
            "N",
            &[("x", pick(&|i| i.force_n.x)), ("z", pick(&|i| i.force_n.z))],
        ),
    ];
    files
        .figures
        .push(save_stack(dir, "insert.png", &insert_panels)?);
    if !rec.flow_control.is_empty() {
        files.figures.push(flow_control_figure(rec, dir)?);
    }

    let csv = dir.join("telemetry.csv");
    let (text, rows) = csv_table(rec, segments);
    std::fs::write(&csv, text).map_err(werr(&csv))?;
    files.csv = csv;
    files.rows = rows;
    Ok(files)
}

/// Setpoint and measured rate over the commanded and actual insert height, with the
/// command's limits: the closed loop of examples/flow_controller.rs on one time axis.
fn flow_control_figure(rec: &Recording, dir: &Path) -> Result<PathBuf, ReportError> {
    let t: Vec<f64> = rec.flow_control.iter().map(|m| m.sim_time_s).collect();
    let pick = |f: &dyn Fn(&FlowControl) -> f64| -> Vec<f64> {
        rec.flow_control.iter().map(|m| f(&m.msg)).collect()
    };
    let mut rate = LineChart::new(
        "flow control: mass discharge rate",
        "simulation time (s)",
        "kg/s",
    );
    let (x, y) = staircase(&t, &pick(&|m| m.setpoint_mass_kg_per_s));
    rate.series("setpoint", &x, &y);
    rate.series("measured", &t, &pick(&|m| m.mass_kg_per_s));
    rate.size(900, 360);
    let mut height = LineChart::new(
        "flow control: insert height above the orifice",
        "simulation time (s)",
        "mm",
    );
    let (x, y) = staircase(&t, &pick(&|m| 1e3 * m.command_height_above_orifice_m));
    height.series("command", &x, &y);
    height.series("current", &t, &pick(&|m| 1e3 * m.height_above_orifice_m));
    height.series("limit max", &t, &pick(&|m| 1e3 * m.command_max_m));
    height.size(900, 360);
    save_stack(dir, "flow_control.png", &[rate, height])
}

/// (x, y) as a step function: each value holds until the next sample.
fn staircase(x: &[f64], y: &[f64]) -> (Vec<f64>, Vec<f64>) {
    let mut xs = Vec::with_capacity(2 * x.len());
    let mut ys = Vec::with_capacity(2 * y.len());
    for (i, (&xi, &yi)) in x.iter().zip(y).enumerate() {
        if i > 0 {
            xs.push(xi);
            ys.push(y[i - 1]);
        }
        xs.push(xi);
        ys.push(yi);
    }
    (xs, ys)
}

/// Simulation times of the parameter changes (not the start event listing every parameter).
fn change_times(rec: &Recording) -> Vec<f64> {
    rec.parameter_events
        .iter()
        .filter(|e| !e.msg.changed_parameters.is_empty() || !e.msg.deleted_parameters.is_empty())
        .map(|e| e.sim_time_s)
        .collect()
}

/// Vertical grey lines at the parameter changes, spanning the data.
fn with_markers(chart: &mut LineChart, changes: &[f64], data: &[f64]) {
    let finite = data.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    if changes.is_empty() || lo > hi {
        return;
    }
    let mut x = Vec::new();
    let mut y = Vec::new();
    for &t in changes {
        x.extend([t, t, f64::NAN]);
        y.extend([lo, hi, f64::NAN]);
    }
    chart.series_with_color(
        "parameter change",
        &x,
        &y,
        crate::report::Rgb(150, 150, 150),
    );
}

/// Renders the charts one below the other into a single PNG.
fn save_stack(dir: &Path, name: &str, charts: &[LineChart]) -> Result<PathBuf, ReportError> {
    let path = dir.join(name);
    let figures: Vec<Canvas> = charts.iter().map(|c| c.render().canvas).collect();
    let width = figures.iter().map(Canvas::width).max().unwrap_or(1);
    let height: u32 = figures.iter().map(Canvas::height).sum::<u32>().max(1);
    let mut pixels = Vec::with_capacity(3 * width as usize * height as usize);
    for canvas in &figures {
        for y in 0..canvas.height() {
            for x in 0..width {
                let c = canvas
                    .pixel(x, y)
                    .unwrap_or(crate::report::Rgb(255, 255, 255));
                pixels.extend([c.0, c.1, c.2]);
            }
        }
    }
    let io = |source| ReportError::Write {
        path: path.clone(),
        source,
    };
    let file = BufWriter::new(File::create(&path).map_err(io)?);
    let mut encoder = png::Encoder::new(file, width, height);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder
        .write_header()
        .map_err(|e| io(std::io::Error::other(e)))?;
    writer
        .write_image_data(&pixels)
        .map_err(|e| io(std::io::Error::other(e)))?;
    writer.finish().map_err(|e| io(std::io::Error::other(e)))?;
    Ok(path)
}

/// One row per wall_pressure message, joined with the latest discharge_rate and insert
/// messages stamped at or before it.
fn csv_table(rec: &Recording, segments: usize) -> (String, usize) {
    let mut text = String::from(
        "log_time_ns,sim_time_s,particles_per_s,mass_kg_per_s,cumulative_particles,cumulative_mass_kg,particles_in_silo,\
insert_enabled,insert_moving,target_vertex_angle_deg,vertex_angle_deg,target_height_above_orifice_m,height_above_orifice_m,base_radius_m,\
insert_force_x_n,insert_force_y_n,insert_force_z_n",
    );
    for side in ["left", "right"] {
        for k in 1..=segments {
            let _ = write!(text, ",{side}_s{k}_pa");
        }
    }
    text.push('\n');
    let mut discharge = sorted_by_stamp(&rec.discharge);
    let mut insert = sorted_by_stamp(&rec.insert);
    let (mut d, mut i) = (None, None);
    let mut wall = sorted_by_stamp(&rec.wall_pressure);
    wall.reverse();
    discharge.reverse();
    insert.reverse();
    let mut rows = 0;
    while let Some(w) = wall.pop() {
        while discharge
            .last()
            .is_some_and(|m| m.sim_time_s <= w.sim_time_s)
        {
            d = discharge.pop();
        }
        while insert.last().is_some_and(|m| m.sim_time_s <= w.sim_time_s) {
            i = insert.pop();
        }
        let _ = write!(text, "{},{}", w.log_time_ns, w.sim_time_s);
        match d {
            Some(d) => {
                let d = &d.msg;
                let _ = write!(
                    text,
                    ",{},{},{},{},{}",
                    d.particles_per_s,
                    d.mass_kg_per_s,
                    d.cumulative_particles,
                    d.cumulative_mass_kg,
                    d.particles_in_silo
                );
            }
            None => text.push_str(",,,,,"),
        }
        match i {
            Some(i) => {
                let i = &i.msg;
                let _ = write!(
                    text,
                    ",{},{},{},{},{},{},{},{},{},{}",
                    u8::from(i.enabled),
                    u8::from(i.moving),
                    i.target_vertex_angle_deg,
                    i.vertex_angle_deg,
                    i.target_height_above_orifice_m,
                    i.height_above_orifice_m,
                    i.base_radius_m,
                    i.force_n.x,
                    i.force_n.y,
                    i.force_n.z
                );
            }
            None => text.push_str(",,,,,,,,,,"),
        }
        for side in [&w.msg.left_pressure_pa, &w.msg.right_pressure_pa] {
            for p in &side[..segments] {
                let _ = write!(text, ",{p}");
            }
        }
        text.push('\n');
        rows += 1;
    }
    (text, rows)
}

fn sorted_by_stamp<T>(items: &[Stamped<T>]) -> Vec<&Stamped<T>> {
    let mut v: Vec<&Stamped<T>> = items.iter().collect();
    v.sort_by(|a, b| a.sim_time_s.total_cmp(&b.sim_time_s));
    v
}

/// A short text summary of the recording: counts per topic and the parameter changes.
pub fn describe(rec: &Recording) -> String {
    let mut text = String::new();
    for (topic, n) in &rec.counts {
        let _ = writeln!(text, "{topic}: {n} messages");
    }
    for e in &rec.parameter_events {
        for p in &e.msg.changed_parameters {
            let _ = writeln!(
                text,
                "t = {:.3} s: {} = {}",
                e.sim_time_s,
                p.name,
                parameter_text(&p.value)
            );
        }
    }
    if let Some(why) = &rec.stopped {
        let _ = writeln!(
            text,
            "truncated recording, read up to its last complete chunk ({why})"
        );
    }
    text
}

fn parameter_text(v: &crate::msg::ParameterValue) -> String {
    match v.r#type {
        ParameterType::PARAMETER_BOOL => v.bool_value.to_string(),
        ParameterType::PARAMETER_INTEGER => v.integer_value.to_string(),
        ParameterType::PARAMETER_DOUBLE => v.double_value.to_string(),
        ParameterType::PARAMETER_STRING => v.string_value.clone(),
        ParameterType::PARAMETER_DOUBLE_ARRAY => format!("{:?}", v.double_array_value),
        other => format!("(type {other})"),
    }
}
