//! A ROS 2 peer of `silo-dem node` on ros2-client, secured by SROS2 exactly as the node is
//! (`ROS_SECURITY_ENABLE`, `ROS_SECURITY_STRATEGY`, `ROS_SECURITY_KEYSTORE`, `--enclave`), or
//! not at all when those are unset: the peer of tests/sros2.rs. One JSON line per command on
//! stdout.
//!
//! ```text
//! sros2_peer [--enclave /silo_dem_monitor] [--node /silo_dem] clock SECONDS
//! sros2_peer ... get NAME SECONDS            ({"get": 90.0}, or "not set")
//! sros2_peer ... set NAME VALUE SECONDS      (VALUE: a double)
//! ```
//! `clock` counts the `/clock` messages received in SECONDS (stops at 20). `get`/`set` call the
//! node's parameter service through [`silo_dem::ros::param_client::call`] (the request is
//! written again until answered, no spinner needed) for up to SECONDS; a client the local
//! access control refuses to create is reported as `"denied"`.

use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use ros2_client::{
    qos::{History, WhenFull},
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, QosProfile, ServiceMapping,
    ServiceTypeName,
};
use serde_json::{json, Value};
use silo_dem::config::ParameterValue;
use silo_dem::msg::{self, Clock, ParameterType};
use silo_dem::ros::interfaces::{
    GetParametersRequest, GetParametersResponse, SetParametersRequest, SetParametersResponse,
};
use silo_dem::ros::param_client::{call, service_qos, ParamClientError};
use silo_dem::ros::security::{context_options, resolve, SecurityEnv};

fn main() -> anyhow::Result<()> {
    env_logger::init();
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut enclave = None;
    let mut target = "/silo_dem".to_string();
    while args.first().is_some_and(|a| a.starts_with("--")) {
        let flag = args.remove(0);
        let value = if args.is_empty() {
            bail!("{flag} needs a value")
        } else {
            args.remove(0)
        };
        match flag.as_str() {
            "--enclave" => enclave = Some(value),
            "--node" => target = value,
            _ => bail!("unknown option {flag}"),
        }
    }
    let arg = |i: usize, what: &str| args.get(i).with_context(|| format!("{what} missing"));
    let seconds = |i: usize| -> anyhow::Result<Duration> {
        let s: f64 = arg(i, "SECONDS")?.parse().context("SECONDS")?;
        Ok(Duration::from_secs_f64(s))
    };
    let domain = std::env::var("ROS_DOMAIN_ID")
        .ok()
        .map(|d| d.parse::<u16>())
        .transpose()
        .context("ROS_DOMAIN_ID")?
        .unwrap_or(0);
    let security = resolve(&SecurityEnv::from_process(), enclave.as_deref())?;
    let context = Context::with_options(context_options(domain, &security))
        .map_err(|e| anyhow::anyhow!("participant: {e:?}"))?;
    let mut node = context
        .new_node(
            NodeName::new("/", "sros2_peer").expect("node name"),
            NodeOptions::new()
                .enable_rosout(false)
                .start_parameter_services(false),
        )
        .map_err(|e| anyhow::anyhow!("node: {e:?}"))?;

    let line = match args.first().map(String::as_str) {
        Some("clock") => clock(&mut node, seconds(1)?)?,
        Some("get") => {
            let request = GetParametersRequest {
                names: vec![arg(1, "NAME")?.clone()],
            };
            let reply = |r: GetParametersResponse| match r.values.first() {
                Some(v) if v.r#type == ParameterType::PARAMETER_DOUBLE => json!(v.double_value),
                _ => json!("not set"),
            };
            let service = Service::new(&target, "get_parameters", "GetParameters", "get");
            service.call(&mut node, request, seconds(2)?, reply)?
        }
        Some("set") => {
            let value: f64 = arg(2, "VALUE")?.parse().context("VALUE")?;
            let request = SetParametersRequest {
                parameters: vec![msg::Parameter {
                    name: arg(1, "NAME")?.clone(),
                    value: (&ParameterValue::Double(value)).into(),
                }],
            };
            let reply = |r: SetParametersResponse| match r.results.first() {
                Some(r) if r.successful => json!("ok"),
                _ => json!("refused"),
            };
            let service = Service::new(&target, "set_parameters", "SetParameters", "set");
            service.call(&mut node, request, seconds(3)?, reply)?
        }
        _ => bail!(
            "usage: sros2_peer [--enclave E] [--node N] clock S | get NAME S | set NAME VALUE S"
        ),
    };
    println!("{line}");
    drop(node);
    Ok(())
}

/// Counts `/clock` messages for `duration` (20 are enough; the rest of the window is for a
/// slow handshake).
fn clock(node: &mut Node, duration: Duration) -> anyhow::Result<Value> {
    let qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 10 });
    let topic = node
        .create_topic(
            &Name::new("/", "clock").expect("name"),
            MessageTypeName::new("rosgraph_msgs", "Clock"),
            &qos,
        )
        .map_err(|e| anyhow::anyhow!("topic: {e:?}"))?;
    let sub = match node.create_subscription::<Clock>(&topic, None) {
        Err(e) => return Ok(json!({ "clock": "denied", "error": format!("{e:?}") })),
        Ok(sub) => sub,
    };
    // The spinner's own /clock reader is a second reader of /clock in this participant (the
    // case of vendor/rustdds/PATCHED.md change 5). It starts only now: RustDDS 0.15.1 can
    // deadlock when two threads create endpoints at once (a reader's access check holds the
    // security plugins while it locks the participant, create_topic the other way round).
    let spinner = node
        .spinner()
        .map_err(|e| anyhow::anyhow!("spinner: {e:?}"))?;
    std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    let end = Instant::now() + duration;
    let mut count = 0u64;
    let mut last = None;
    while Instant::now() < end && count < 20 {
        match sub.take() {
            Ok(Some((m, _))) => {
                count += 1;
                last = Some(m.clock.sec as f64 + m.clock.nanosec as f64 * 1e-9);
            }
            _ => std::thread::sleep(Duration::from_millis(5)),
        }
    }
    Ok(json!({ "clock": count, "last": last }))
}

/// One `rcl_interfaces` service of the target node, and the JSON key its outcome goes under.
struct Service<'a> {
    node: &'a str,
    service: &'a str,
    type_name: &'a str,
    key: &'a str,
}

impl<'a> Service<'a> {
    fn new(node: &'a str, service: &'a str, type_name: &'a str, key: &'a str) -> Self {
        Service {
            node,
            service,
            type_name,
            key,
        }
    }

    /// `{key: reply(..)}`, or `"denied"` (access control refused the client), `"timeout"`,
    /// `"error"`.
    fn call<Req, Resp>(
        &self,
        node: &mut Node,
        request: Req,
        limit: Duration,
        reply: impl FnOnce(Resp) -> Value,
    ) -> anyhow::Result<Value>
    where
        Req: ros2_client::Message + Clone + 'static,
        Resp: ros2_client::Message + 'static,
    {
        let name = Name::new(self.node, self.service)
            .map_err(|e| anyhow::anyhow!("service name {}/{}: {e:?}", self.node, self.service))?;
        let client = node.create_client::<Req, Resp>(
            ServiceMapping::Enhanced,
            &name,
            &ServiceTypeName::new("rcl_interfaces", self.type_name),
            service_qos(),
            service_qos(),
        );
        let key = self.key;
        Ok(match client {
            Err(e) => json!({ key: "denied", "error": format!("{e:?}") }),
            Ok(client) => match call(&client, request, &format!("{name}"), limit) {
                Ok(r) => json!({ key: reply(r) }),
                Err(ParamClientError::Timeout { .. }) => json!({ key: "timeout" }),
                Err(e) => json!({ key: "error", "error": e.to_string() }),
            },
        })
    }
}
