//! Creating a node the way ROS 2 users expect: domain and discovery range from the
//! environment, name, namespace, remaps and parameters from `--ros-args`, sim time from
//! `/clock` (`rosgraph_msgs/msg/Clock`), logs to stderr and `/rosout`, clean shutdown on
//! SIGINT and SIGTERM.

use std::net::Ipv4Addr;
use std::sync::atomic::{AtomicBool, AtomicI64, Ordering};
use std::sync::{Arc, Mutex};

use futures::StreamExt;
use ros2_client::{Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, Subscription};
use rustdds::DomainParticipantBuilder;

use shepherd_msgs::RosMessage;

use crate::args::{qualify, validate_namespace, validate_node_name, RosArgs};
use crate::params::{flatten, resolve, NodeParameters};
use crate::qos::Qos;
use crate::topic::TopicDef;
use crate::{dds_error, RuntimeError};

/// `/clock` as ROS 2 publishes it (`rosgraph_msgs/msg/Clock`), which a node with
/// `use_sim_time` follows.
pub const CLOCK_TOPIC: &str = "/clock";
/// The QoS of `/clock`: rclcpp's ClockQoS (best effort, volatile, keep last 1), which
/// `ros2 bag play --clock` and Gazebo publish and every node subscribes with.
pub const CLOCK_QOS: Qos = Qos::SensorData(1);

/// `ROS_AUTOMATIC_DISCOVERY_RANGE` (ROS 2 Iron and later).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiscoveryRange {
    /// Only peers on this host: loopback only.
    Localhost,
    /// The default: every interface.
    Subnet,
    /// No discovery of other participants.
    Off,
}

impl DiscoveryRange {
    /// `ROS_AUTOMATIC_DISCOVERY_RANGE`; unset, Humble's `ROS_LOCALHOST_ONLY=1` means
    /// LOCALHOST (as rmw does for it on Iron and later).
    pub fn from_env() -> Result<DiscoveryRange, RuntimeError> {
        match std::env::var("ROS_AUTOMATIC_DISCOVERY_RANGE").ok().filter(|v| !v.trim().is_empty()).ok_or(()) {
            Err(()) => match std::env::var("ROS_LOCALHOST_ONLY").as_deref().map(str::trim) {
                Ok("1") => Ok(DiscoveryRange::Localhost),
                Ok("0") | Ok("") | Err(_) => Ok(DiscoveryRange::Subnet),
                Ok(v) => Err(RuntimeError::Env { name: "ROS_LOCALHOST_ONLY", value: v.to_string(), why: "expected 1 or 0".into() }),
            },
            Ok(v) => match v.trim().to_ascii_uppercase().as_str() {
                "SUBNET" | "SYSTEM_DEFAULT" => Ok(DiscoveryRange::Subnet),
                "LOCALHOST" => Ok(DiscoveryRange::Localhost),
                "OFF" => Ok(DiscoveryRange::Off),
                _ => Err(RuntimeError::Env { name: "ROS_AUTOMATIC_DISCOVERY_RANGE", value: v, why: "expected LOCALHOST, SUBNET, OFF or SYSTEM_DEFAULT".into() }),
            },
        }
    }
}

/// `ROS_DOMAIN_ID` (0 when unset), 0..=232 as ROS 2 allows.
pub fn domain_id_from_env() -> Result<u16, RuntimeError> {
    match std::env::var("ROS_DOMAIN_ID") {
        Err(_) => Ok(0),
        Ok(v) if v.trim().is_empty() => Ok(0),
        Ok(v) => match v.trim().parse::<u16>() {
            Ok(d) if d <= 232 => Ok(d),
            _ => Err(RuntimeError::Env { name: "ROS_DOMAIN_ID", value: v, why: "expected an integer from 0 to 232".into() }),
        },
    }
}

/// A DDS participant configured from the environment.
pub fn participant() -> Result<rustdds::DomainParticipant, RuntimeError> {
    let domain = domain_id_from_env()?;
    let range = DiscoveryRange::from_env()?;
    let b = DomainParticipantBuilder::new(domain);
    let b = match range {
        DiscoveryRange::Subnet => b,
        // Multicast only on loopback, only loopback addresses advertised, and the same-host
        // unicast discovery path on.
        DiscoveryRange::Localhost => b.with_only_networks([Ipv4Addr::LOCALHOST]).same_host_loopback(true),
        DiscoveryRange::Off => b.with_only_networks([Ipv4Addr::LOCALHOST]).same_host_loopback(false),
    };
    // Parse the static peers before anything starts: a bad entry is an error naming it.
    let peers = match std::env::var("ROS_STATIC_PEERS") {
        Ok(text) => crate::static_peers::parse(&text)?,
        Err(_) => Vec::new(),
    };
    let dp = b.build().map_err(dds_error(format!("cannot create a participant on domain {domain}")))?;
    if !peers.is_empty() {
        if range == DiscoveryRange::Off {
            log::warn!("ROS_STATIC_PEERS is set but ROS_AUTOMATIC_DISCOVERY_RANGE is OFF: the peers are still announced to");
        }
        let g = rustdds::RTPSEntity::guid(&dp).to_bytes();
        let mut prefix = [0u8; 12];
        prefix.copy_from_slice(&g[..12]);
        crate::static_peers::start(domain, prefix, peers)?;
    }
    Ok(dp)
}

/// Where game time comes from.
#[derive(Clone)]
pub struct Clock {
    sim: Option<Arc<AtomicI64>>,
}

impl Clock {
    /// Nanoseconds now: sim time from `/clock`, or the system clock.
    pub fn now_nanos(&self) -> i64 {
        match &self.sim {
            Some(t) => t.load(Ordering::Relaxed),
            None => std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0),
        }
    }
}

/// A running node with its parameters.
pub struct RosNode {
    pub node: Node,
    pub context: Context,
    pub name: String,
    pub namespace: String,
    pub args: RosArgs,
    pub clock: Clock,
    /// Endpoints made outside ros2-client, announced with the node.
    extra: Arc<Mutex<ExtraEndpoints>>,
    /// Wakes the announcing task when the node's endpoints change.
    changed: Arc<tokio::sync::Notify>,
}

/// A node's raw endpoints (parameter services, the recorder's readers, the player's
/// writers), which ros2-client does not know of.
#[derive(Default)]
struct ExtraEndpoints {
    readers: Vec<ros2_client::Gid>,
    writers: Vec<ros2_client::Gid>,
    announcing: bool,
}

/// How often a node with raw endpoints re-announces its full entity list.
const ANNOUNCE_PERIOD: std::time::Duration = std::time::Duration::from_secs(1);

struct NodeLogger {
    name: String,
    level: log::LevelFilter,
    /// `RCUTILS_CONSOLE_OUTPUT_FORMAT`, or rcutils' default.
    format: String,
    /// `--disable-stdout-logs` turns the console off.
    console: bool,
    /// `--disable-rosout-logs` turns `/rosout` off.
    rosout_on: bool,
    rosout: Mutex<Option<ros2_client::NodeLoggingHandle>>,
}

impl log::Log for NodeLogger {
    fn enabled(&self, m: &log::Metadata) -> bool {
        m.level() <= self.level
    }
    fn log(&self, r: &log::Record) {
        if !self.enabled(r.metadata()) {
            return;
        }
        // This project's logs, and only errors from the DDS stack (its warnings are chatty:
        // message sizes, GUIDs not yet matched).
        let ours = !r.target().starts_with("rustdds") && !r.target().starts_with("ros2_client") && !r.target().starts_with("mio");
        if !ours && (r.level() > log::Level::Error || SHUTTING_DOWN.load(Ordering::Relaxed)) {
            return;
        }
        let msg = format!("{}", r.args());
        // Stamped with the system clock, on the console and on /rosout alike, as rcutils does
        // (also in a node with use_sim_time).
        let now = crate::logging::system_time_ns();
        if self.console {
            let rec = crate::logging::Record {
                severity: crate::logging::severity(r.level()),
                name: &self.name,
                message: &msg,
                function_name: r.module_path().unwrap_or(""),
                file_name: r.file().unwrap_or(""),
                line_number: r.line().unwrap_or(0),
                time_ns: now,
            };
            eprintln!("{}", crate::logging::render(&self.format, &rec));
        }
        if !ours || !self.rosout_on {
            return;
        }
        use ros2_client::RosoutRaw;
        if let Ok(h) = self.rosout.lock() {
            if let Some(h) = h.as_ref() {
                let level = match r.level() {
                    log::Level::Error => ros2_client::ros2::LogLevel::Error,
                    log::Level::Warn => ros2_client::ros2::LogLevel::Warn,
                    log::Level::Info => ros2_client::ros2::LogLevel::Info,
                    _ => ros2_client::ros2::LogLevel::Debug,
                };
                h.rosout_raw(ros2_client::builtin_interfaces::Time::from_nanos(now), level, &self.name, &msg, r.file().unwrap_or(""), r.module_path().unwrap_or(""), r.line().unwrap_or(0));
            }
        }
    }
    fn flush(&self) {}
}

static LOGGER: std::sync::OnceLock<&'static NodeLogger> = std::sync::OnceLock::new();

/// Set once shutdown starts: the DDS stack's teardown complaints are not news then.
static SHUTTING_DOWN: AtomicBool = AtomicBool::new(false);

/// Marks the start of a node's own shutdown (it ends by itself, not on a signal): the DDS
/// stack's teardown complaints are muted from here on.
pub fn begin_shutdown() {
    SHUTTING_DOWN.store(true, Ordering::Relaxed);
}

/// The ROS logger name of node `fq`: `ns.node`, without the leading slash.
fn logger_name(fq: &str) -> String {
    fq.trim_start_matches('/').replace('/', ".")
}

/// Installs the node logger as the `log` backend (once per process), unless the process
/// has its own (`take_over` false).
fn install_logger(fq: &str, args: &RosArgs, take_over: bool) -> Option<&'static NodeLogger> {
    if !take_over {
        return None;
    }
    let name = logger_name(fq);
    let level = args.level_of(&name);
    let logger: &'static NodeLogger = Box::leak(Box::new(NodeLogger {
        name,
        level,
        format: crate::logging::format_from_env(),
        console: args.stdout_logs,
        rosout_on: args.rosout_logs,
        rosout: Mutex::new(None),
    }));
    if LOGGER.set(logger).is_ok() {
        log::set_logger(logger).ok();
        log::set_max_level(level);
    }
    LOGGER.get().copied()
}

impl RosNode {
    /// Parses the command line, resolves parameters, creates the participant and the node;
    /// a node whose parameters have `use_sim_time` set follows `/clock`. Errors name what
    /// was wrong (bad argument, parameter, environment variable).
    pub fn init<P: NodeParameters>(default_name: &str) -> Result<(RosNode, P), RuntimeError> {
        let args = RosArgs::parse(std::env::args().skip(1), default_name)?;
        let name = args.node_name.clone().unwrap_or_else(|| default_name.to_string());
        let namespace = args.namespace.clone().unwrap_or_else(|| "/".to_string());
        let fq = qualify(&name, &namespace);
        let logger = install_logger(&fq, &args, true);
        let params: P = resolve(&name, &fq, &args)?;
        let use_sim_time = flatten(&params).iter().any(|(k, v)| k == "use_sim_time" && v.as_bool() == Some(true));
        let node = RosNode::create(args, name, namespace, use_sim_time, logger)?;
        Ok((node, params))
    }

    /// A node for a tool (no command line of its own, wall-clock time); logs go to the
    /// tool's own logger.
    pub fn plain(name: &str) -> Result<RosNode, RuntimeError> {
        let logger = install_logger(&qualify(name, "/"), &RosArgs::default(), false);
        RosNode::create(RosArgs::default(), name.to_string(), "/".to_string(), false, logger)
    }

    fn create(args: RosArgs, name: String, namespace: String, use_sim_time: bool, logger: Option<&'static NodeLogger>) -> Result<RosNode, RuntimeError> {
        let fq = qualify(&name, &namespace);
        let context = Context::from_domain_participant(participant()?).map_err(dds_error("cannot create the ROS context"))?;
        validate_node_name(&name).and_then(|()| validate_namespace(&namespace)).map_err(RuntimeError::Args)?;
        let node_name = NodeName::new(&namespace, &name).map_err(|e| RuntimeError::Args(format!("bad node name '{namespace}' / '{name}': {e:?}")))?;
        let node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(true).start_parameter_services(false))
            .map_err(dds_error(format!("cannot create node {fq}")))?;
        let clock = Clock { sim: use_sim_time.then(|| Arc::new(AtomicI64::new(0))) };
        if let Some(logger) = logger {
            if let Ok(mut h) = logger.rosout.lock() {
                *h = Some(node.logging_handle());
            }
        }
        Ok(RosNode { node, context, name, namespace, args, clock, extra: Arc::default(), changed: Arc::default() })
    }

    pub fn fq_name(&self) -> String {
        qualify(&self.name, &self.namespace)
    }

    fn topic<M: RosMessage>(&mut self, def: &TopicDef<M>, qos: Qos) -> Result<rustdds::Topic, RuntimeError> {
        let ns = self.namespace.clone();
        self.topic_in(def, qos, &ns)
    }

    fn topic_in<M: RosMessage>(&mut self, def: &TopicDef<M>, qos: Qos, namespace: &str) -> Result<rustdds::Topic, RuntimeError> {
        let fq = self.args.remap(def.name, namespace);
        let name = Name::parse(&fq).map_err(|e| RuntimeError::Args(format!("bad topic name '{fq}': {e:?}")))?;
        self.node
            .create_topic(&name, MessageTypeName::new(M::PACKAGE, M::NAME), &qos.profile())
            .map_err(dds_error(format!("cannot create topic {fq}")))
    }

    /// A publisher with the QoS the topic offers.
    pub fn publisher<M: RosMessage>(&mut self, def: &TopicDef<M>) -> Result<Publisher<M>, RuntimeError> {
        let t = self.topic(def, def.qos)?;
        let p = self.node.create_publisher::<M>(&t, Some(def.qos.profile())).map_err(dds_error(format!("cannot publish {}", def.name)))?;
        self.changed.notify_one();
        Ok(p)
    }

    /// A subscription with the QoS the topic's subscriptions request.
    pub fn subscription<M: RosMessage + 'static>(&mut self, def: &TopicDef<M>) -> Result<Subscription<M>, RuntimeError> {
        let t = self.topic(def, def.sub_qos)?;
        let s = self.node.create_subscription::<M>(&t, Some(def.sub_qos.profile())).map_err(dds_error(format!("cannot subscribe {}", def.name)))?;
        self.changed.notify_one();
        Ok(s)
    }

    /// A subscription to `def` resolved in `namespace` instead of the node's own (a tool
    /// that watches several node sets).
    pub fn subscription_in<M: RosMessage + 'static>(&mut self, def: &TopicDef<M>, namespace: &str) -> Result<Subscription<M>, RuntimeError> {
        let t = self.topic_in(def, def.sub_qos, namespace)?;
        let s = self.node.create_subscription::<M>(&t, Some(def.sub_qos.profile())).map_err(dds_error(format!("cannot subscribe {}", def.resolved(namespace))))?;
        self.changed.notify_one();
        Ok(s)
    }

    /// Serves the ROS 2 parameter services over `params`: names in `live` may be set while
    /// the node runs (each accepted set arrives on the returned channel), the rest are
    /// read-only. Spawns the service task on the current tokio runtime.
    pub fn serve_parameters<P: NodeParameters>(&self, params: &P, live: &[&'static str]) -> Result<tokio::sync::watch::Receiver<P>, RuntimeError> {
        let (tx, rx) = tokio::sync::watch::channel(params.clone());
        let store = crate::param_service::ParamStore::new(&self.fq_name(), params, live, move |p| {
            let _ = tx.send(p);
        });
        let (task, readers, writers) = crate::param_service::services(&self.context.domain_participant(), &self.fq_name(), store)?;
        self.announce_endpoints(&readers, &writers)?;
        tokio::spawn(task);
        Ok(rx)
    }

    /// Announces endpoints made outside ros2-client (raw readers and writers) as this
    /// node's, in `ros_discovery_info`, so `ros2 node info` and `ros2 topic info -v` name
    /// their node. ros2-client announces only its own entities and offers no way to add
    /// others, so the node's full list (ros2-client's plus these) goes out on a writer of
    /// this participant now, again at once after every change of the node's endpoints
    /// (ros2-client's shorter announcement of a new endpoint is followed by the full one),
    /// and every second after. Spawns the announcing task (once) on the current tokio
    /// runtime.
    pub fn announce_endpoints(&self, readers: &[rustdds::GUID], writers: &[rustdds::GUID]) -> Result<(), RuntimeError> {
        let start = {
            let mut e = self.extra.lock().map_err(|_| RuntimeError::Args("endpoint registry poisoned".into()))?;
            e.readers.extend(readers.iter().map(|g| ros2_client::Gid::from(*g)));
            e.writers.extend(writers.iter().map(|g| ros2_client::Gid::from(*g)));
            !std::mem::replace(&mut e.announcing, true)
        };
        self.changed.notify_one();
        if !start {
            return Ok(());
        }
        use ros2_client::builtin_topics::ros_discovery;
        let dp = self.context.domain_participant();
        let topic = dp
            .create_topic(ros_discovery::TOPIC_NAME.to_string(), ros_discovery::TYPE_NAME.to_string(), &ros_discovery::QOS_PUB, rustdds::TopicKind::NoKey)
            .map_err(dds_error("cannot create the ros_discovery_info topic"))?;
        let writer = dp
            .create_publisher(&ros_discovery::QOS_PUB)
            .map_err(dds_error("cannot create a publisher for ros_discovery_info"))?
            .create_datawriter_no_key_cdr::<ros2_client::entities_info::ParticipantEntitiesInfo>(&topic, None)
            .map_err(dds_error("cannot create a ros_discovery_info writer"))?;
        // As ros2-client counts its own announcing writer as each node's.
        if let Ok(mut e) = self.extra.lock() {
            e.writers.push(ros2_client::Gid::from(rustdds::RTPSEntity::guid(&writer)));
        }
        let (context, extra, fq, changed) = (self.context.clone(), self.extra.clone(), self.fq_name(), self.changed.clone());
        tokio::spawn(async move {
            loop {
                let info = context.participant_entities_info();
                let nodes = info
                    .nodes()
                    .iter()
                    .cloned()
                    .map(|mut n| {
                        if n.fully_qualified_name() == fq {
                            if let Ok(e) = extra.lock() {
                                e.readers.iter().for_each(|g| n.add_reader(*g));
                                e.writers.iter().for_each(|g| n.add_writer(*g));
                            }
                        }
                        n
                    })
                    .collect();
                let full = ros2_client::entities_info::ParticipantEntitiesInfo::new(info.gid(), nodes);
                if let Err(e) = writer.write(full, None) {
                    log::debug!("ros_discovery_info not sent: {e:?}");
                }
                tokio::select! {
                    _ = tokio::time::sleep(ANNOUNCE_PERIOD) => {}
                    _ = changed.notified() => {}
                }
            }
        });
        Ok(())
    }

    /// Follows `/clock` when the node uses sim time. Returns a future to spawn.
    pub fn clock_task(&mut self) -> Result<Option<impl std::future::Future<Output = ()> + 'static>, RuntimeError> {
        let Some(t) = self.clock.sim.clone() else {
            return Ok(None);
        };
        const CLOCK: TopicDef<shepherd_msgs::rosgraph_msgs::msg::Clock> = TopicDef::new(CLOCK_TOPIC, CLOCK_QOS, "", &[]);
        let sub = self.subscription(&CLOCK)?;
        Ok(Some(async move {
            let mut s = std::pin::pin!(sub.async_stream());
            while let Some(r) = s.next().await {
                match r {
                    Ok((c, _)) => t.store(c.clock.to_nanos(), Ordering::Relaxed),
                    Err(e) => log::warn!("malformed /clock sample ignored: {e:?}"),
                }
            }
        }))
    }

    /// Resolves when SIGINT or SIGTERM arrives.
    pub fn shutdown_signal(&self) -> impl std::future::Future<Output = ()> + 'static {
        async move {
            use tokio::signal::unix::{signal, SignalKind};
            match (signal(SignalKind::terminate()), signal(SignalKind::interrupt())) {
                (Ok(mut term), Ok(mut int)) => tokio::select! {
                    _ = term.recv() => log::info!("SIGTERM: shutting down"),
                    _ = int.recv() => log::info!("SIGINT: shutting down"),
                },
                (Err(e), _) | (_, Err(e)) => {
                    log::error!("cannot watch SIGINT/SIGTERM ({e}); the node stops only when killed");
                    std::future::pending::<()>().await;
                }
            }
            SHUTTING_DOWN.store(true, Ordering::Relaxed);
        }
    }
}

/// Drops a tool's DDS entities (participant, writers) with logging muted: RustDDS reports
/// full internal channels while it tears down, which is not news to the user.
pub fn quiet_teardown<T>(entities: T) {
    let level = log::max_level();
    log::set_max_level(log::LevelFilter::Off);
    drop(entities);
    std::thread::sleep(std::time::Duration::from_millis(50));
    log::set_max_level(level);
}
