//! A closed-loop flow controller as a second ROS 2 node: it holds a mass-flow setpoint by
//! moving the silo node's insert through the standard parameter services.
//!
//!     silo-dem node &
//!     cargo run --release --example flow_controller -- [--record flow.mcap] \
//!         --ros-args -p target_mass_rate_kg_per_s:=0.12 [-p silo_node:=/silo_dem] [-r __node:=flow_controller]
//!     ros2 param set /flow_controller target_mass_rate_kg_per_s 0.15
//!
//! * subscribes `<silo_node>/discharge_rate` and `<silo_node>/insert` (reliable, keep last 10,
//!   the node's QoS);
//! * reads the output limits from the descriptor range of `insert.height_above_orifice_m`
//!   (describe_parameters) and the start height (get_parameters); a PI law with a clamped
//!   integrator ([`silo_dem::ros::flow_pi`]) computes the height every `period_s` of simulated
//!   time from the rate's stamps, and `set_parameters` sends it when it changed;
//! * a refused or unanswered set is logged with its reason and the loop goes on;
//! * publishes `silo_dem/msg/FlowControl` (setpoint, measured rate, error, command, height,
//!   limits, saturated) on `~/flow_control` after every update, and with `--record FILE.mcap`
//!   writes the same messages to an MCAP file that `silo-dem report` draws;
//! * its parameters (served by ros2-client's parameter services, so `ros2 param` works):
//!   `target_mass_rate_kg_per_s`, `kp_m_s_per_kg`, `ki_m_per_kg`, `period_s`, `start_after_s`
//!   (all live) and `silo_node` (start-up only); `start_after_s` (no control before this stamp: the node's rate needs one
//!   rate window of flow). Gains and their reasons: docs/flow_control.md.
//!
//! SIGINT/SIGTERM end it (the recording is finished first).

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

use anyhow::{bail, Context as _};
use log::{info, warn};
use ros2_client::{
    qos::{Durability, History, WhenFull},
    Context, ContextOptions, MessageTypeName, Name, NodeName, NodeOptions, ParameterValue,
    QosProfile, ServiceMapping,
};
use silo_dem::config::ParameterValue as Value;
use silo_dem::msg::{encode_cdr, DischargeRate, FlowControl, InsertState, RosMessage};
use silo_dem::ros::flow_pi::{FlowPi, PiGains};
use silo_dem::ros::param_client::{ParamClient, ParamClientError};
use silo_dem::ros::RosArgs;

const HEIGHT: &str = "insert.height_above_orifice_m";
const TARGET: &str = "target_mass_rate_kg_per_s";
const KP: &str = "kp_m_s_per_kg";
const KI: &str = "ki_m_per_kg";

/// Start-up values of the parameters; `-p name:=value` overrides them.
struct Settings {
    target: f64,
    kp: f64,
    ki: f64,
    period_s: f64,
    start_after_s: f64,
    silo_node: String,
}

impl Settings {
    fn from_ros_args(ros: &RosArgs) -> anyhow::Result<Settings> {
        let mut s = Settings {
            target: 0.15,
            kp: 0.1,
            ki: 0.25,
            period_s: 0.05,
            start_after_s: 1.0,
            silo_node: "/silo_dem".into(),
        };
        for (key, value) in &ros.params {
            let number = || -> anyhow::Result<f64> {
                let v: f64 = value
                    .parse()
                    .with_context(|| format!("-p {key}:={value}: not a number"))?;
                if !v.is_finite() || v < 0.0 {
                    bail!("-p {key}:={value}: must be finite and >= 0");
                }
                Ok(v)
            };
            match key.as_str() {
                TARGET => s.target = number()?,
                KP => s.kp = number()?,
                KI => s.ki = number()?,
                "period_s" => s.period_s = number()?,
                "start_after_s" => s.start_after_s = number()?,
                "silo_node" => s.silo_node = value.clone(),
                _ => bail!(
                    "unknown parameter '{key}' (expected {TARGET}, {KP}, {KI}, period_s, start_after_s, silo_node)"
                ),
            }
        }
        if s.period_s <= 0.0 {
            bail!("period_s must be > 0 (simulated seconds between updates)");
        }
        Ok(s)
    }
}

fn qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

fn domain() -> anyhow::Result<u16> {
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.trim().is_empty() => v
            .trim()
            .parse::<u16>()
            .ok()
            .filter(|d| *d <= 232)
            .with_context(|| format!("ROS_DOMAIN_ID='{v}' is not a domain id (0..=232)")),
        _ => Ok(0),
    }
}

type Validator = dyn Fn(&str, &ParameterValue) -> Result<(), String> + Send + Sync;

/// Numbers are live when finite and >= 0 (period_s > 0); `silo_node` is fixed at start-up
/// (the validator also sees the declared values, so its own value passes).
fn validator(silo_node: String) -> Box<Validator> {
    Box::new(move |name, value| match (name, value) {
        ("period_s", ParameterValue::Double(v)) if v.is_finite() && *v > 0.0 => Ok(()),
        (TARGET | KP | KI | "start_after_s", ParameterValue::Double(v))
            if v.is_finite() && *v >= 0.0 =>
        {
            Ok(())
        }
        ("silo_node", ParameterValue::String(v)) if *v == silo_node => Ok(()),
        ("silo_node", _) => Err("silo_node is set at start-up only".into()),
        _ => Err(format!(
            "{name} must be a finite double >= 0 (period_s > 0)"
        )),
    })
}

fn double(node: &ros2_client::Node, name: &str, fallback: f64) -> f64 {
    match node.get_parameter(name) {
        Some(ParameterValue::Double(v)) => v,
        _ => fallback,
    }
}

/// The `--record` file: FlowControl messages on one channel, as the node's recorder writes
/// them (ros2msg schema, CDR payloads; log time wall clock, publish time simulation time).
struct FlowRecording {
    writer: mcap::Writer<BufWriter<File>>,
    channel: u16,
    sequence: u32,
}

impl FlowRecording {
    fn create(path: &str, topic: &str) -> anyhow::Result<FlowRecording> {
        let file = File::create(path).with_context(|| format!("cannot create {path}"))?;
        let mut writer = mcap::WriteOptions::new()
            .profile("ros2")
            .create(BufWriter::new(file))?;
        let schema = writer.add_schema(
            FlowControl::type_name(),
            "ros2msg",
            FlowControl::schema_text().as_bytes(),
        )?;
        let channel = writer.add_channel(schema, topic, "cdr", &BTreeMap::new())?;
        Ok(FlowRecording {
            writer,
            channel,
            sequence: 0,
        })
    }

    fn write(&mut self, msg: &FlowControl) -> anyhow::Result<()> {
        self.sequence += 1;
        let header = mcap::records::MessageHeader {
            channel_id: self.channel,
            sequence: self.sequence,
            log_time: silo_dem::record::wall_time_ns(),
            publish_time: msg.header.stamp.as_nanos(),
        };
        self.writer
            .write_to_known_channel(&header, &encode_cdr(msg)?)?;
        Ok(())
    }
}

fn main() -> anyhow::Result<()> {
    env_logger::Builder::from_env(
        env_logger::Env::default().default_filter_or("info,rustdds=warn,ros2_client=warn"),
    )
    .init();
    let args: Vec<String> = std::env::args().skip(1).collect();
    let (rest, ros) = RosArgs::split(&args)?;
    let record_path = match rest.as_slice() {
        [] => None,
        [flag, path] if flag == "--record" => Some(path.clone()),
        _ => bail!("usage: flow_controller [--record FILE.mcap] [--ros-args ...]; got {rest:?}"),
    };
    let s = Settings::from_ros_args(&ros)?;
    let node_name = ros.node_name.clone().unwrap_or("flow_controller".into());
    let namespace = ros.namespace().to_string();

    let context = Context::with_options(ContextOptions::new().domain_id(domain()?))?;
    let mut node = context.new_node(
        NodeName::new(&namespace, &node_name).map_err(|e| anyhow::anyhow!("{e:?}"))?,
        NodeOptions::new()
            .enable_rosout(true)
            .declare_parameter(TARGET, ParameterValue::Double(s.target))
            .declare_parameter(KP, ParameterValue::Double(s.kp))
            .declare_parameter(KI, ParameterValue::Double(s.ki))
            .declare_parameter("period_s", ParameterValue::Double(s.period_s))
            .declare_parameter("start_after_s", ParameterValue::Double(s.start_after_s))
            .declare_parameter("silo_node", ParameterValue::String(s.silo_node.clone()))
            .parameter_validator(validator(s.silo_node.clone())),
    )?;
    let own = node.fully_qualified_name();
    let silo = s.silo_node.trim_end_matches('/');
    let topic = |name: &str, ty: &str| -> anyhow::Result<ros2_client::dds::rustdds::Topic> {
        let full = Name::parse(name).map_err(|e| anyhow::anyhow!("topic {name}: {e:?}"))?;
        Ok(node.create_topic(&full, MessageTypeName::new("silo_dem", ty), &qos())?)
    };
    let rate_topic = topic(&format!("{silo}/discharge_rate"), "DischargeRate")?;
    let insert_topic = topic(&format!("{silo}/insert"), "InsertState")?;
    let own_topic_name = format!("{}/flow_control", own.trim_end_matches('/'));
    let flow_topic = topic(&own_topic_name, "FlowControl")?;
    let rates = node.create_subscription::<DischargeRate>(&rate_topic, None)?;
    let inserts = node.create_subscription::<InsertState>(&insert_topic, None)?;
    let publisher = node.create_publisher::<FlowControl>(&flow_topic, None)?;
    let client = ParamClient::new(
        &mut node,
        silo,
        ServiceMapping::Enhanced,
        Duration::from_secs(5),
    )?;
    let mut recording = match &record_path {
        Some(p) => Some(FlowRecording::create(p, &own_topic_name)?),
        None => None,
    };
    // The spinner serves our parameter services (get/set/describe ...).
    let spinner = node.spinner()?;
    std::thread::spawn(move || futures::executor::block_on(spinner.spin()));

    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone())?;
    }

    // Output limits and the start height, from the silo node (retried until it answers).
    let (range, start) = loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        match client
            .double_range(HEIGHT)
            .and_then(|r| Ok((r, client.get_double(HEIGHT)?)))
        {
            Ok(v) => break v,
            Err(e @ ParamClientError::Timeout { .. }) => info!("waiting for {silo}: {e}"),
            Err(e) => bail!("{silo}: {e}"),
        }
    };
    info!(
        "{own}: holding {} kg/s on {silo}, height {start} m within [{}, {}] m",
        s.target, range.from, range.to
    );
    let gains = |node: &ros2_client::Node| PiGains {
        kp_m_s_per_kg: double(node, KP, s.kp),
        ki_m_per_kg: double(node, KI, s.ki),
    };
    let mut pi = FlowPi::new(gains(&node), range.from, range.to, start);
    let mut sent = start;
    let mut height = start;
    let mut last_update: Option<f64> = None;
    let mut last_stamp = f64::NEG_INFINITY;
    while !stop.load(Ordering::Relaxed) {
        while let Ok(Some((m, _))) = inserts.take() {
            height = m.height_above_orifice_m;
        }
        let mut latest = None;
        while let Ok(Some((m, _))) = rates.take() {
            latest = Some(m);
        }
        let Some(rate) = latest else {
            std::thread::sleep(Duration::from_millis(5));
            continue;
        };
        let t = rate.header.stamp.as_nanos() as f64 * 1e-9;
        if t < last_stamp {
            // The simulation was reset: start again from where the insert is.
            info!("{own}: simulation time went back to {t} s; controller restarted");
            pi = FlowPi::new(gains(&node), range.from, range.to, height);
            last_update = None;
        }
        last_stamp = t;
        let (start_after_s, period_s) = (
            double(&node, "start_after_s", s.start_after_s),
            double(&node, "period_s", s.period_s),
        );
        if t < start_after_s || last_update.is_some_and(|u| t - u < period_s) {
            continue;
        }
        let dt = last_update.map_or(0.0, |u| t - u);
        last_update = Some(t);
        let setpoint = double(&node, TARGET, s.target);
        pi.gains = gains(&node);
        let error = setpoint - rate.mass_kg_per_s;
        let out = pi.update(error, dt);
        // Below a tenth of a millimetre a move is noise; the limits are always sent exactly.
        if (out.command_m - sent).abs() > 1e-4 || (out.saturated && out.command_m != sent) {
            match client.set_one(HEIGHT, Value::Double(out.command_m)) {
                Ok(()) => sent = out.command_m,
                Err(e) => warn!("{own}: {HEIGHT} := {:.5} m not applied: {e}", out.command_m),
            }
        }
        let msg = FlowControl {
            header: rate.header.clone(),
            setpoint_mass_kg_per_s: setpoint,
            mass_kg_per_s: rate.mass_kg_per_s,
            error_kg_per_s: error,
            command_height_above_orifice_m: sent,
            height_above_orifice_m: height,
            command_min_m: range.from,
            command_max_m: range.to,
            saturated: out.saturated,
        };
        if let Some(r) = recording.as_mut() {
            r.write(&msg)?;
        }
        if let Err(e) = publisher.publish(msg) {
            warn!("{own}: cannot publish {own_topic_name}: {e:?}");
        }
    }
    if let Some(mut r) = recording {
        r.writer.finish()?;
        info!(
            "{own}: recording {} finished",
            record_path.unwrap_or_default()
        );
    }
    Ok(())
}
