//! A client of another node's `rcl_interfaces` parameter services (get, set, describe), as
//! `ros2 param` uses them: what the flow controller and `experiment --node` drive the node with.
//!
//! Calls block the caller until the reply or the timeout, polling the reply reader every
//! millisecond; nothing here needs a ros2-client `Spinner`. A request written before the
//! server's request reader has matched is lost on a volatile topic, so every call re-sends
//! its request every [`ParamClient::RESEND_EVERY`] until answered: sets are idempotent, so a
//! duplicate write is harmless. Replies to other requests (earlier, timed-out calls) are
//! skipped by request id.

use std::time::{Duration, Instant};

use ros2_client::{
    qos::{Durability, History, WhenFull},
    Client, Name, Node, QosProfile, ServiceMapping, ServiceTypeName,
};
use thiserror::Error;

use crate::config::ParameterValue;
use crate::msg::{self, ParameterType};
use crate::ros::interfaces::{
    DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest,
    GetParametersResponse, ParameterDescriptor, SetParametersRequest, SetParametersResponse,
};

#[derive(Debug, Error)]
pub enum ParamClientError {
    #[error("invalid node name '{name}': {message}")]
    Name { name: String, message: String },
    #[error("cannot create the client of {service}: {message}")]
    Create { service: String, message: String },
    #[error("{service}: no reply within {timeout:?}")]
    Timeout { service: String, timeout: Duration },
    #[error("{service}: {message}")]
    Transport { service: String, message: String },
    #[error("{service}: {expected} parameters asked, {got} in the reply")]
    Length {
        service: String,
        expected: usize,
        got: usize,
    },
    /// The remote node answered `successful=false`.
    #[error("setting '{name}' was refused: {reason}")]
    Refused { name: String, reason: String },
    #[error("parameter '{name}' is not set on the remote node")]
    NotSet { name: String },
    #[error("parameter '{name}' has no floating-point range in its descriptor")]
    NoRange { name: String },
}

/// The `floating_point_range` of a descriptor: the allowed values of a double parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoubleRange {
    pub from: f64,
    pub to: f64,
}

impl DoubleRange {
    pub fn clamp(&self, v: f64) -> f64 {
        v.clamp(self.from, self.to)
    }
}

/// The three services of one remote node.
pub struct ParamClient {
    node_name: String,
    get: Client<GetParametersRequest, GetParametersResponse>,
    set: Client<SetParametersRequest, SetParametersResponse>,
    describe: Client<DescribeParametersRequest, DescribeParametersResponse>,
    timeout: Duration,
}

/// rclcpp's services default: reliable, volatile, keep last 10 (what the node serves with).
pub fn service_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::DEFAULT)
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: 10 })
}

impl ParamClient {
    /// Interval at which an unanswered request is written again.
    pub const RESEND_EVERY: Duration = Duration::from_millis(500);

    /// A client of `remote_node` (fully qualified, e.g. `/silo_dem`), on `node`'s participant;
    /// `timeout` bounds each call.
    pub fn new(
        node: &mut Node,
        remote_node: &str,
        mapping: ServiceMapping,
        timeout: Duration,
    ) -> Result<ParamClient, ParamClientError> {
        let name = |service: &str| {
            Name::new(remote_node, service).map_err(|e| ParamClientError::Name {
                name: remote_node.to_string(),
                message: format!("{e:?}"),
            })
        };
        let create_err = |service: &str| {
            let service = format!("{remote_node}/{service}");
            move |e: ros2_client::CreateError| ParamClientError::Create {
                service,
                message: format!("{e:?}"),
            }
        };
        macro_rules! client {
            ($service:expr, $ty:expr) => {
                node.create_client(
                    mapping,
                    &name($service)?,
                    &ServiceTypeName::new("rcl_interfaces", $ty),
                    service_qos(),
                    service_qos(),
                )
                .map_err(create_err($service))?
            };
        }
        Ok(ParamClient {
            node_name: remote_node.to_string(),
            get: client!("get_parameters", "GetParameters"),
            set: client!("set_parameters", "SetParameters"),
            describe: client!("describe_parameters", "DescribeParameters"),
            timeout,
        })
    }

    pub fn remote_node(&self) -> &str {
        &self.node_name
    }

    /// Values of `names`, index-aligned (a name the remote node does not know is NOT_SET).
    pub fn get(&self, names: &[&str]) -> Result<Vec<msg::ParameterValue>, ParamClientError> {
        let service = self.service("get_parameters");
        let request = GetParametersRequest {
            names: names.iter().map(|s| s.to_string()).collect(),
        };
        let reply = call(&self.get, request, &service, self.timeout)?;
        check_len(&service, names.len(), reply.values.len())?;
        Ok(reply.values)
    }

    /// One double parameter (an integer one is converted).
    pub fn get_double(&self, name: &str) -> Result<f64, ParamClientError> {
        let v = self.get(&[name])?.remove(0);
        match v.r#type {
            ParameterType::PARAMETER_DOUBLE => Ok(v.double_value),
            ParameterType::PARAMETER_INTEGER => Ok(v.integer_value as f64),
            _ => Err(ParamClientError::NotSet {
                name: name.to_string(),
            }),
        }
    }

    /// SetParameters: one result per change, index-aligned; a refusal is a result with
    /// `successful=false` and its reason, not an error.
    pub fn set(
        &self,
        changes: &[(&str, ParameterValue)],
    ) -> Result<Vec<crate::ros::interfaces::SetParametersResult>, ParamClientError> {
        let service = self.service("set_parameters");
        let request = SetParametersRequest {
            parameters: changes
                .iter()
                .map(|(name, value)| msg::Parameter {
                    name: name.to_string(),
                    value: value.into(),
                })
                .collect(),
        };
        let reply = call(&self.set, request, &service, self.timeout)?;
        check_len(&service, changes.len(), reply.results.len())?;
        Ok(reply.results)
    }

    /// Sets one parameter; a refusal is [`ParamClientError::Refused`] with the node's reason.
    pub fn set_one(&self, name: &str, value: ParameterValue) -> Result<(), ParamClientError> {
        let result = self.set(&[(name, value)])?.remove(0);
        if result.successful {
            Ok(())
        } else {
            Err(ParamClientError::Refused {
                name: name.to_string(),
                reason: result.reason,
            })
        }
    }

    /// Descriptors of `names`, index-aligned.
    pub fn describe(&self, names: &[&str]) -> Result<Vec<ParameterDescriptor>, ParamClientError> {
        let service = self.service("describe_parameters");
        let request = DescribeParametersRequest {
            names: names.iter().map(|s| s.to_string()).collect(),
        };
        let reply = call(&self.describe, request, &service, self.timeout)?;
        check_len(&service, names.len(), reply.descriptors.len())?;
        Ok(reply.descriptors)
    }

    /// The floating-point range of one double parameter's descriptor.
    pub fn double_range(&self, name: &str) -> Result<DoubleRange, ParamClientError> {
        let d = self.describe(&[name])?.remove(0);
        if d.r#type == ParameterType::PARAMETER_NOT_SET {
            return Err(ParamClientError::NotSet {
                name: name.to_string(),
            });
        }
        d.floating_point_range
            .first()
            .map(|r| DoubleRange {
                from: r.from_value,
                to: r.to_value,
            })
            .ok_or_else(|| ParamClientError::NoRange {
                name: name.to_string(),
            })
    }

    fn service(&self, service: &str) -> String {
        format!("{}/{service}", self.node_name)
    }
}

fn check_len(service: &str, expected: usize, got: usize) -> Result<(), ParamClientError> {
    if expected == got {
        Ok(())
    } else {
        Err(ParamClientError::Length {
            service: service.to_string(),
            expected,
            got,
        })
    }
}

/// Sends `request` (again every RESEND_EVERY) until its reply arrives or `timeout` passes;
/// for a client of one service (examples/sros2_peer calls one at a time).
pub fn call<Req, Resp>(
    client: &Client<Req, Resp>,
    request: Req,
    service: &str,
    timeout: Duration,
) -> Result<Resp, ParamClientError>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let transport = |message: String| ParamClientError::Transport {
        service: service.to_string(),
        message,
    };
    let end = Instant::now() + timeout;
    let mut sent = Vec::new();
    let mut next_send = Instant::now();
    loop {
        let now = Instant::now();
        if now >= next_send {
            let id = client
                .send_request(request.clone())
                .map_err(|e| transport(format!("cannot send the request: {e:?}")))?;
            sent.push(id);
            next_send = now + ParamClient::RESEND_EVERY;
        }
        while let Some((id, reply)) = client
            .receive_response()
            .map_err(|e| transport(format!("cannot read the reply: {e:?}")))?
        {
            if sent.contains(&id) {
                return Ok(reply);
            }
        }
        if now >= end {
            return Err(ParamClientError::Timeout {
                service: service.to_string(),
                timeout,
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}
