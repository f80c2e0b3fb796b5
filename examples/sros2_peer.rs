//! A ROS 2 peer of `silo-dem node` on ros2-client, secured by SROS2 exactly as the node is
//! (`ROS_SECURITY_ENABLE`, `ROS_SECURITY_STRATEGY`, `ROS_SECURITY_KEYSTORE`, `--enclave`), or
//! not at all when those are unset: the peer of tests/sros2.rs. One JSON line per command on
//! stdout.
//!
//! ```text
//! sros2_peer [--enclave /silo_dem_monitor] [--node /silo_dem] clock SECONDS
//! sros2_peer ... get NAME SECONDS
//! sros2_peer ... set NAME VALUE SECONDS      (VALUE: a double)
//! ```
//! `clock` counts the `/clock` messages received in SECONDS (stops at 20). `get`/`set` wait up to SECONDS
//! for the service and its reply; a client the local access control refuses to create is
//! reported as `"denied"`.

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::{bail, Context as _};
use futures::FutureExt;
use ros2_client::rcl_interfaces::{
    GetParametersRequest, GetParametersResponse, SetParametersRequest, SetParametersResponse,
};
use ros2_client::{
    qos::{History, WhenFull},
    Context, MessageTypeName, Name, NodeName, NodeOptions, Parameter, ParameterValue, QosProfile,
    ServiceMapping, ServiceTypeName,
};
use serde_json::json;
use silo_dem::msg::Clock;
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
    let seconds = |i: usize| -> anyhow::Result<Duration> {
        let s: f64 = args
            .get(i)
            .context("SECONDS missing")?
            .parse()
            .context("SECONDS")?;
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
    let spinner = node
        .spinner()
        .map_err(|e| anyhow::anyhow!("spinner: {e:?}"))?;
    std::thread::spawn(move || futures::executor::block_on(spinner.spin()));
    let qos = QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .history(History::KeepLast { depth: 10 });

    let line = match args.first().map(String::as_str) {
        Some("clock") => {
            let duration = seconds(1)?;
            let topic = node
                .create_topic(
                    &Name::new("/", "clock").expect("name"),
                    MessageTypeName::new("rosgraph_msgs", "Clock"),
                    &qos,
                )
                .map_err(|e| anyhow::anyhow!("topic: {e:?}"))?;
            match node.create_subscription::<Clock>(&topic, None) {
                Err(e) => json!({ "clock": "denied", "error": format!("{e:?}") }),
                Ok(sub) => {
                    let end = Instant::now() + duration;
                    let mut count = 0u64;
                    let mut last = None;
                    // 20 messages are enough; the rest of the window is for slow handshakes.
                    while Instant::now() < end && count < 20 {
                        match sub.take() {
                            Ok(Some((m, _))) => {
                                count += 1;
                                last = Some(m.clock.sec as f64 + m.clock.nanosec as f64 * 1e-9);
                            }
                            _ => std::thread::sleep(Duration::from_millis(5)),
                        }
                    }
                    json!({ "clock": count, "last": last })
                }
            }
        }
        Some("get") => {
            let name = args.get(1).context("NAME missing")?.clone();
            let duration = seconds(2)?;
            match node.create_client::<GetParametersRequest, GetParametersResponse>(
                ServiceMapping::Enhanced,
                &service_name(&target, "get_parameters")?,
                &ServiceTypeName::new("rcl_interfaces", "GetParameters"),
                qos.clone(),
                qos.clone(),
            ) {
                Err(e) => json!({ "get": "denied", "error": format!("{e:?}") }),
                Ok(client) => {
                    let call = async {
                        client.wait_for_service(&node).await;
                        settle_keys();
                        let id = client
                            .async_send_request(GetParametersRequest {
                                names: vec![name.clone()],
                            })
                            .await
                            .map_err(|e| format!("{e:?}"))?;
                        client
                            .async_receive_response(id)
                            .await
                            .map_err(|e| format!("{e:?}"))
                    };
                    match within(duration, call) {
                        None => json!({ "get": "timeout" }),
                        Some(Err(e)) => json!({ "get": "error", "error": e }),
                        Some(Ok(r)) => {
                            let value = r.values.into_iter().next().map(ParameterValue::from);
                            json!({ "get": format!("{value:?}") })
                        }
                    }
                }
            }
        }
        Some("set") => {
            let name = args.get(1).context("NAME missing")?.clone();
            let value: f64 = args
                .get(2)
                .context("VALUE missing")?
                .parse()
                .context("VALUE")?;
            let duration = seconds(3)?;
            match node.create_client::<SetParametersRequest, SetParametersResponse>(
                ServiceMapping::Enhanced,
                &service_name(&target, "set_parameters")?,
                &ServiceTypeName::new("rcl_interfaces", "SetParameters"),
                qos.clone(),
                qos.clone(),
            ) {
                Err(e) => json!({ "set": "denied", "error": format!("{e:?}") }),
                Ok(client) => {
                    let call = async {
                        client.wait_for_service(&node).await;
                        settle_keys();
                        let request = SetParametersRequest {
                            parameter: vec![Parameter {
                                name: name.clone(),
                                value: ParameterValue::Double(value),
                            }
                            .into()],
                        };
                        let id = client
                            .async_send_request(request)
                            .await
                            .map_err(|e| format!("{e:?}"))?;
                        client
                            .async_receive_response(id)
                            .await
                            .map_err(|e| format!("{e:?}"))
                    };
                    match within(duration, call) {
                        None => json!({ "set": "timeout" }),
                        Some(Err(e)) => json!({ "set": "error", "error": e }),
                        Some(Ok(r)) => {
                            let ok = r.results.first().map(|r| r.successful);
                            let reason = r.results.first().map(|r| r.reason.clone());
                            json!({ "set": if ok == Some(true) { "ok" } else { "refused" }, "reason": reason })
                        }
                    }
                }
            }
        }
        _ => bail!(
            "usage: sros2_peer [--enclave E] [--node N] clock S | get NAME S | set NAME VALUE S"
        ),
    };
    println!("{line}");
    drop(node);
    Ok(())
}

fn service_name(node: &str, service: &str) -> anyhow::Result<Name> {
    Name::new(node, service).map_err(|e| anyhow::anyhow!("service name {node}/{service}: {e:?}"))
}

/// RustDDS matches secured endpoints before their key exchange is done, and a request or
/// reply written in that window can be lost for good (docs/security.md): give it time.
fn settle_keys() {
    if std::env::var("ROS_SECURITY_ENABLE").as_deref() == Ok("true") {
        std::thread::sleep(Duration::from_secs(2));
    }
}

/// Runs `fut` to completion or gives up after `limit` (a sleeping thread wakes the executor).
fn within<T>(limit: Duration, fut: impl Future<Output = T>) -> Option<T> {
    let (tx, rx) = futures::channel::oneshot::channel::<()>();
    std::thread::spawn(move || {
        std::thread::sleep(limit);
        let _ = tx.send(());
    });
    futures::executor::block_on(async {
        futures::select! {
            v = fut.fuse() => Some(v),
            _ = rx.fuse() => None,
        }
    })
}
