//! `shepherd param get|set|list NODE ...`: a parameter client like `ros2 param`, speaking
//! either request format (Fast DDS, or rmw_cyclonedds with `--mapping cyclone`) through
//! ros2-client's own service client.

use crate::cli::{ParamCommand, ParamOpts};

use anyhow::{anyhow, bail, Context, Result};
use std::time::{Duration, Instant};

use node_runtime::param_service::{from_parameter_value, to_parameter_value};
use node_runtime::{Qos, RosNode};
use ros2_client::{Message, Name, ServiceMapping, ServiceTypeName};
use shepherd_msgs::rcl_interfaces::msg::Parameter;
use shepherd_msgs::rcl_interfaces::srv;

/// Which request format to speak.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Mapping {
    /// rmw_fastrtps (ROS 2's default RMW): request id as the sample identity.
    Fastdds,
    /// rmw_cyclonedds: a guid + sequence header in the payload.
    Cyclone,
}

impl Mapping {
    fn service_mapping(self) -> ServiceMapping {
        match self {
            Mapping::Fastdds => ServiceMapping::Enhanced,
            Mapping::Cyclone => ServiceMapping::Cyclone,
        }
    }
}

fn call<Req, Resp>(ros: &mut RosNode, node: &str, service: &str, srv_type: &str, mapping: Mapping, req: Req, timeout: Duration) -> Result<Resp>
where
    Req: Message + Clone + 'static,
    Resp: Message + 'static,
{
    let fq = if node.starts_with('/') { node.to_string() } else { format!("/{node}") };
    let name = Name::parse(&format!("{fq}/{service}")).map_err(|e| anyhow!("bad node name '{node}': {e:?}"))?;
    let client = ros
        .node
        .create_client::<Req, Resp>(mapping.service_mapping(), &name, &ServiceTypeName::new("rcl_interfaces", srv_type), Qos::Reliable(10).profile(), Qos::Reliable(10).profile())
        .map_err(|e| anyhow!("cannot create a client for {fq}/{service}: {e:?}"))?;
    let end = Instant::now() + timeout;
    let mut sent = Vec::new();
    let mut resend = Instant::now();
    while Instant::now() < end {
        if Instant::now() >= resend {
            // Until discovery has matched the service, requests are lost: send again.
            if let Ok(id) = client.send_request(req.clone()) {
                sent.push(id);
            }
            resend = Instant::now() + Duration::from_millis(500);
        }
        match client.receive_response() {
            Ok(Some((id, resp))) if sent.contains(&id) => return Ok(resp),
            Ok(_) => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => bail!("malformed reply from {fq}/{service}: {e:?}"),
        }
    }
    bail!("no reply from {fq}/{service} within {:.1} s (is the node running, on this ROS_DOMAIN_ID?)", timeout.as_secs_f64())
}

pub fn get(node: &str, name: &str, mapping: Mapping, timeout: Duration) -> Result<serde_json::Value> {
    let mut ros = RosNode::plain("shepherd_param")?;
    let r: srv::GetParameters_Response = call(&mut ros, node, "get_parameters", "GetParameters", mapping, srv::GetParameters_Request { names: vec![name.into()] }, timeout)?;
    let v = r.values.first().ok_or_else(|| anyhow!("empty reply"))?;
    from_parameter_value(v).map_err(|_| anyhow!("parameter '{name}' is not set on {node}"))
}

/// Sets `name` to `value` (YAML scalar); the node's reason on refusal.
pub fn set(node: &str, name: &str, value: &str, mapping: Mapping, timeout: Duration) -> Result<()> {
    let yaml: serde_yaml::Value = serde_yaml::from_str(value).unwrap_or(serde_yaml::Value::String(value.into()));
    let json = serde_json::to_value(&yaml).context("value")?;
    let mut ros = RosNode::plain("shepherd_param")?;
    let req = srv::SetParameters_Request { parameters: vec![Parameter { name: name.into(), value: to_parameter_value(&json) }] };
    let r: srv::SetParameters_Response = call(&mut ros, node, "set_parameters", "SetParameters", mapping, req, timeout)?;
    let res = r.results.first().ok_or_else(|| anyhow!("empty reply"))?;
    if !res.successful {
        // A long value is shown by its start and length, so the node's reason stays readable.
        let shown = if value.chars().count() > 80 { format!("{}... ({} bytes)", value.chars().take(60).collect::<String>(), value.len()) } else { value.to_string() };
        bail!("{node} refused {name} := {shown}: {}", res.reason);
    }
    Ok(())
}

pub fn list(node: &str, mapping: Mapping, timeout: Duration) -> Result<Vec<String>> {
    let mut ros = RosNode::plain("shepherd_param")?;
    let r: srv::ListParameters_Response = call(&mut ros, node, "list_parameters", "ListParameters", mapping, srv::ListParameters_Request::default(), timeout)?;
    Ok(r.result.names)
}

/// `shepherd param`.
pub fn run(p: ParamCommand) -> Result<()> {
    let timeout = |o: &ParamOpts| -> Result<Duration> { Ok(Duration::from_secs_f64(o.timeout)) };
    match p {
        ParamCommand::Get { node, name, opts } => println!("{}", get(&node, &name, opts.mapping, timeout(&opts)?)?),
        ParamCommand::Set { node, name, value, opts } => {
            set(&node, &name, &value, opts.mapping, timeout(&opts)?)?;
            println!("set {name} := {value} on {node}");
        }
        ParamCommand::List { node, opts } => {
            for n in list(&node, opts.mapping, timeout(&opts)?)? {
                println!("{n}");
            }
        }
    }
    Ok(())
}
