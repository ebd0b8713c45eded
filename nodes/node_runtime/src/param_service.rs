//! ROS 2 parameter services (`get_parameters`, `set_parameters`, `set_parameters_atomically`,
//! `list_parameters`, `describe_parameters`, `get_parameter_types`) over a node's typed
//! parameter struct, answering both request formats in use: Fast DDS's (the request id
//! travels as the sample identity, the reply carries it as related_sample_identity) and
//! rmw_cyclonedds' (a 16-byte client guid + sequence header before the request, echoed
//! before the reply). Each request is decoded both ways; the one that accounts for every
//! byte decides the format. A set goes through the same type checks and validation as the
//! command line; parameters the node cannot apply while running are reported read-only.

use std::sync::{Arc, Mutex};

use futures::StreamExt;
use rustdds::dds::statusevents::{DataWriterStatus, StatusEvented};
use rustdds::{RTPSEntity, SampleIdentity, SequenceNumber, WriteOptionsBuilder, GUID};
use serde::{de::DeserializeOwned, Serialize};
use serde_json::Value;

use shepherd_msgs::rcl_interfaces::msg::{ListParametersResult, Parameter, ParameterDescriptor, ParameterEvent, ParameterType, ParameterValue, SetParametersResult};
use shepherd_msgs::rcl_interfaces::srv as srv;

use crate::params::{flatten, set, NodeParameters};
use crate::qos::Qos;
use crate::raw::{decode_exact, encode, raw_reader, raw_writer, RawCdr, RawReader, RawWriter};
use crate::RuntimeError;

/// How a request arrived, to answer in kind.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RequestFormat {
    FastDds,
    Cyclone([u8; 16]),
}

/// Splits a request body into its format and the decoded request.
pub fn decode_request<Req: DeserializeOwned>(body: &[u8]) -> Option<(RequestFormat, Req)> {
    if let Some(r) = decode_exact::<Req>(body) {
        return Some((RequestFormat::FastDds, r));
    }
    if body.len() >= 16 {
        if let Some(r) = decode_exact::<Req>(&body[16..]) {
            let mut h = [0u8; 16];
            h.copy_from_slice(&body[..16]);
            return Some((RequestFormat::Cyclone(h), r));
        }
    }
    None
}

/// The reply body for a request of `format`.
pub fn encode_reply<Resp: Serialize>(format: RequestFormat, resp: &Resp) -> Vec<u8> {
    let body = encode(resp);
    match format {
        RequestFormat::FastDds => body,
        RequestFormat::Cyclone(h) => {
            let mut v = h.to_vec();
            v.extend_from_slice(&body);
            v
        }
    }
}

/// A node's parameters as the services see them.
pub struct ParamStore {
    node: String,
    tree: Value,
    descriptions: Vec<(&'static str, String)>,
    /// Top-level names the node applies while running.
    live: Vec<&'static str>,
    apply: Applier,
    /// `/parameter_events` not yet published: the node's parameters at start (as new), then
    /// one event per accepted set (as changed).
    events: Vec<ParameterEvent>,
}

/// Checks a whole parameter tree and hands it to the node (an error says why not).
type Applier = Box<dyn Fn(&Value) -> Result<(), String> + Send>;

pub fn to_parameter_value(v: &Value) -> ParameterValue {
    let mut p = ParameterValue::default();
    match v {
        Value::Null => p.r#type = ParameterType::PARAMETER_NOT_SET,
        Value::Bool(b) => (p.r#type, p.bool_value) = (ParameterType::PARAMETER_BOOL, *b),
        Value::Number(n) if n.is_i64() || n.is_u64() => (p.r#type, p.integer_value) = (ParameterType::PARAMETER_INTEGER, n.as_i64().unwrap_or(i64::MAX)),
        Value::Number(n) => (p.r#type, p.double_value) = (ParameterType::PARAMETER_DOUBLE, n.as_f64().unwrap_or(f64::NAN)),
        Value::String(s) => (p.r#type, p.string_value) = (ParameterType::PARAMETER_STRING, s.clone()),
        Value::Array(a) if a.iter().all(|x| x.is_boolean()) && !a.is_empty() => (p.r#type, p.bool_array_value) = (ParameterType::PARAMETER_BOOL_ARRAY, a.iter().filter_map(|x| x.as_bool()).collect()),
        Value::Array(a) if a.iter().all(|x| x.is_i64()) && !a.is_empty() => (p.r#type, p.integer_array_value) = (ParameterType::PARAMETER_INTEGER_ARRAY, a.iter().filter_map(|x| x.as_i64()).collect()),
        Value::Array(a) if a.iter().all(|x| x.is_string()) && !a.is_empty() => (p.r#type, p.string_array_value) = (ParameterType::PARAMETER_STRING_ARRAY, a.iter().filter_map(|x| x.as_str().map(String::from)).collect()),
        Value::Array(a) => (p.r#type, p.double_array_value) = (ParameterType::PARAMETER_DOUBLE_ARRAY, a.iter().filter_map(|x| x.as_f64()).collect()),
        Value::Object(_) => p.r#type = ParameterType::PARAMETER_NOT_SET,
    }
    p
}

pub fn from_parameter_value(p: &ParameterValue) -> Result<Value, String> {
    Ok(match p.r#type {
        ParameterType::PARAMETER_BOOL => Value::Bool(p.bool_value),
        ParameterType::PARAMETER_INTEGER => Value::from(p.integer_value),
        ParameterType::PARAMETER_DOUBLE => serde_json::Number::from_f64(p.double_value).map(Value::Number).ok_or("a double parameter must be finite")?,
        ParameterType::PARAMETER_STRING => Value::String(p.string_value.clone()),
        ParameterType::PARAMETER_BOOL_ARRAY => Value::from(p.bool_array_value.clone()),
        ParameterType::PARAMETER_INTEGER_ARRAY => Value::from(p.integer_array_value.clone()),
        ParameterType::PARAMETER_DOUBLE_ARRAY => Value::from(p.double_array_value.clone()),
        ParameterType::PARAMETER_STRING_ARRAY => Value::from(p.string_array_value.clone()),
        ParameterType::PARAMETER_NOT_SET => return Err("parameters cannot be unset".into()),
        t => return Err(format!("unsupported parameter type {t}")),
    })
}

impl ParamStore {
    pub fn new<P: NodeParameters>(node: &str, params: &P, live: &[&'static str], on_change: impl Fn(P) + Send + 'static) -> ParamStore {
        let node_name = node.to_string();
        let mut store = ParamStore {
            node: node.to_string(),
            tree: serde_json::to_value(params).expect("parameters serialise"),
            descriptions: P::descriptions(),
            live: live.to_vec(),
            apply: Box::new(move |tree: &Value| {
                let p: P = serde_json::from_value(tree.clone()).map_err(|e| e.to_string())?;
                p.validate().map_err(|e| format!("{node_name}: {e}"))?;
                on_change(p);
                Ok(())
            }),
            events: Vec::new(),
        };
        let all: Vec<Parameter> = flatten(&store.tree).into_iter().map(|(name, v)| Parameter { value: to_parameter_value(&v), name }).collect();
        store.events.push(ParameterEvent { node: store.node.clone(), new_parameters: all, ..ParameterEvent::default() });
        store
    }

    /// Records an accepted change of `names` for `/parameter_events`.
    fn changed(&mut self, names: &[&str]) {
        let changed = names.iter().map(|n| Parameter { name: n.to_string(), value: to_parameter_value(&self.get(n)) }).collect();
        self.events.push(ParameterEvent { node: self.node.clone(), changed_parameters: changed, ..ParameterEvent::default() });
    }

    /// The parameter events not yet published, oldest first.
    pub fn take_events(&mut self) -> Vec<ParameterEvent> {
        std::mem::take(&mut self.events)
    }

    fn get(&self, name: &str) -> Value {
        let mut cur = &self.tree;
        for part in name.split('.') {
            match cur.get(part) {
                Some(c) => cur = c,
                None => return Value::Null,
            }
        }
        if cur.is_object() {
            Value::Null
        } else {
            cur.clone()
        }
    }

    pub fn names(&self) -> Vec<String> {
        flatten(&self.tree).into_iter().map(|(k, _)| k).collect()
    }

    fn is_live(&self, name: &str) -> bool {
        let top = name.split('.').next().unwrap_or(name);
        self.live.contains(&top)
    }

    fn set_one(&mut self, tree: &mut Value, p: &Parameter) -> Result<(), String> {
        if !self.is_live(&p.name) {
            if self.get(&p.name).is_null() {
                return Err(format!("unknown parameter '{}'", p.name));
            }
            return Err(format!("parameter '{}' is read-only while the node runs; restart it with -p {}:=VALUE", p.name, p.name));
        }
        let v = from_parameter_value(&p.value)?;
        set(tree, &self.node, &p.name, v).map_err(|e| e.to_string())
    }

    pub fn set(&mut self, params: &[Parameter]) -> Vec<SetParametersResult> {
        params
            .iter()
            .map(|p| {
                let mut tree = self.tree.clone();
                match self.set_one(&mut tree, p).and_then(|_| (self.apply)(&tree)) {
                    Ok(()) => {
                        log::info!("parameter {} set", p.name);
                        self.tree = tree;
                        self.changed(&[p.name.as_str()]);
                        SetParametersResult { successful: true, reason: String::new() }
                    }
                    Err(reason) => SetParametersResult { successful: false, reason },
                }
            })
            .collect()
    }

    pub fn set_atomically(&mut self, params: &[Parameter]) -> SetParametersResult {
        let mut tree = self.tree.clone();
        for p in params {
            if let Err(reason) = self.set_one(&mut tree, p) {
                return SetParametersResult { successful: false, reason };
            }
        }
        match (self.apply)(&tree) {
            Ok(()) => {
                self.tree = tree;
                let names: Vec<&str> = params.iter().map(|p| p.name.as_str()).collect();
                self.changed(&names);
                SetParametersResult { successful: true, reason: String::new() }
            }
            Err(reason) => SetParametersResult { successful: false, reason },
        }
    }

    pub fn describe(&self, name: &str) -> ParameterDescriptor {
        let top = name.split('.').next().unwrap_or(name);
        let description = self.descriptions.iter().find(|(n, _)| *n == top).map(|(_, d)| d.clone()).unwrap_or_default();
        ParameterDescriptor { name: name.into(), r#type: to_parameter_value(&self.get(name)).r#type, description, read_only: !self.is_live(name), ..ParameterDescriptor::default() }
    }

    pub fn list(&self, prefixes: &[String]) -> ListParametersResult {
        let names: Vec<String> = self.names().into_iter().filter(|n| prefixes.is_empty() || prefixes.iter().any(|p| n == p || n.starts_with(&format!("{p}.")))).collect();
        let mut groups: Vec<String> = names.iter().filter_map(|n| n.rsplit_once('.').map(|(g, _)| g.to_string())).collect();
        groups.sort();
        groups.dedup();
        ListParametersResult { names, prefixes: groups }
    }
}

struct Endpoint {
    reader: RawReader,
    writer: RawWriter,
    name: &'static str,
}

fn endpoint(dp: &rustdds::DomainParticipant, fq: &str, service: &'static str, srv_type: &str) -> Result<Endpoint, RuntimeError> {
    let q: rustdds::QosPolicies = (&Qos::Reliable(10).profile()).into();
    let base = fq.trim_start_matches('/');
    let reader = raw_reader(dp, &format!("rq/{base}/{service}Request"), &format!("rcl_interfaces::srv::dds_::{srv_type}_Request_"), &q)?;
    let writer = raw_writer(dp, &format!("rr/{base}/{service}Reply"), &format!("rcl_interfaces::srv::dds_::{srv_type}_Response_"), &q)?;
    Ok(Endpoint { reader, writer, name: service })
}

/// The identity a reply names as its related sample, as rmw_fastrtps' service answers:
/// the request's own sequence number, and the GUID of the client's reply reader when the
/// request names one as its related sample (rmw_fastrtps clients send (reader GUID,
/// SEQUENCENUMBER_UNKNOWN) and match a reply by GUID and sequence number), else the
/// request writer's GUID (clients that send no related identity).
fn reply_identity(writer: GUID, sequence_number: SequenceNumber, related: Option<SampleIdentity>) -> SampleIdentity {
    let writer_guid = related.map(|r| r.writer_guid).filter(|g| *g != GUID::GUID_UNKNOWN).unwrap_or(writer);
    SampleIdentity { writer_guid, sequence_number }
}

/// Waits (a bounded time) until the reply writer has matched the client's reply reader,
/// as rmw_fastrtps' service does: a client may send its request as soon as its own
/// endpoints match, before this writer has discovered its reader, and a reply sent then
/// is lost. `matched` holds the readers matched so far (from the writer's status events).
async fn wait_for_reader(ep: &Endpoint, matched: &mut std::collections::BTreeSet<GUID>, reader: GUID) {
    let deadline = std::time::Instant::now() + REPLY_READER_WAIT;
    loop {
        while let Some(status) = ep.writer.try_recv_status() {
            if let DataWriterStatus::PublicationMatched { current, reader, .. } = status {
                if current.count_change() > 0 {
                    matched.insert(reader);
                } else if current.count_change() < 0 {
                    matched.remove(&reader);
                }
            }
        }
        if matched.contains(&reader) {
            return;
        }
        if std::time::Instant::now() > deadline {
            log::warn!("parameter service {}: the client's reply reader {reader:?} is not matched after {:?}; replying anyway", ep.name, REPLY_READER_WAIT);
            return;
        }
        tokio::time::sleep(std::time::Duration::from_millis(10)).await;
    }
}

/// How long a reply waits for the client's reply reader to be matched.
const REPLY_READER_WAIT: std::time::Duration = std::time::Duration::from_secs(2);

/// Publishes the store's pending parameter events, stamped with the wall clock (as rclcpp's
/// parameter service stamps them with its node clock's time of the change).
async fn publish_events(events: &RawWriter, store: &Arc<Mutex<ParamStore>>) {
    let pending = match store.lock() {
        Ok(mut st) => st.take_events(),
        Err(_) => return,
    };
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    for mut e in pending {
        e.stamp = shepherd_msgs::builtin_interfaces::msg::Time { sec: now.as_secs() as i32, nanosec: now.subsec_nanos() };
        if let Err(err) = events.async_write(RawCdr::cdr_le(encode(&e)), None).await {
            log::error!("/parameter_events: not sent: {err:?}");
        }
    }
}

async fn serve<Req: DeserializeOwned, Resp: Serialize>(ep: Endpoint, store: Arc<Mutex<ParamStore>>, events: Arc<RawWriter>, handle: impl Fn(&mut ParamStore, Req) -> Resp) {
    let mut s = std::pin::pin!(ep.reader.as_async_stream());
    let mut matched = std::collections::BTreeSet::new();
    while let Some(r) = s.next().await {
        let dcc = match r {
            Ok(d) => d,
            Err(e) => {
                log::error!("parameter service {}: unreadable request: {e:?}", ep.name);
                continue;
            }
        };
        let identity = reply_identity(dcc.writer_guid(), dcc.sequence_number, dcc.write_options.related_sample_identity());
        let raw = dcc.into_value();
        let Some((format, req)) = decode_request::<Req>(&raw.body) else {
            log::error!("parameter service {}: a request that is neither a Fast DDS nor an rmw_cyclonedds {} request ({} bytes) was ignored", ep.name, ep.name, raw.body.len());
            continue;
        };
        let resp = match store.lock() {
            Ok(mut st) => handle(&mut st, req),
            Err(_) => continue,
        };
        if format == RequestFormat::FastDds && identity.writer_guid.entity_id.entity_kind.is_reader() {
            wait_for_reader(&ep, &mut matched, identity.writer_guid).await;
        }
        let body = encode_reply(format, &resp);
        let opts = WriteOptionsBuilder::new().related_sample_identity(identity).build();
        if let Err(e) = ep.writer.async_write_with_options(RawCdr::cdr_le(body), opts).await {
            log::error!("parameter service {}: reply not sent: {e:?}", ep.name);
        }
        publish_events(&events, &store).await;
    }
}

/// The six services of node `fq` over `store`: a future to spawn, and the GUIDs of the
/// request readers and of the reply and event writers (to announce with the node).
#[allow(clippy::type_complexity)]
pub fn services(dp: &rustdds::DomainParticipant, fq: &str, store: ParamStore) -> Result<(impl std::future::Future<Output = ()> + Send + 'static, Vec<GUID>, Vec<GUID>), RuntimeError> {
    let store = Arc::new(Mutex::new(store));
    let get = endpoint(dp, fq, "get_parameters", "GetParameters")?;
    let set_ = endpoint(dp, fq, "set_parameters", "SetParameters")?;
    let atomic = endpoint(dp, fq, "set_parameters_atomically", "SetParametersAtomically")?;
    let list = endpoint(dp, fq, "list_parameters", "ListParameters")?;
    let describe = endpoint(dp, fq, "describe_parameters", "DescribeParameters")?;
    let types = endpoint(dp, fq, "get_parameter_types", "GetParameterTypes")?;
    // rclcpp's ParameterEventsQoS: reliable, volatile, keep last 1000.
    let eq: rustdds::QosPolicies = (&Qos::Reliable(1000).profile()).into();
    let events = Arc::new(raw_writer(dp, "rt/parameter_events", "rcl_interfaces::msg::dds_::ParameterEvent_", &eq)?);
    let all = [&get, &set_, &atomic, &list, &describe, &types];
    let readers: Vec<GUID> = all.iter().map(|e| e.reader.guid()).collect();
    let writers: Vec<GUID> = all.iter().map(|e| e.writer.guid()).chain([events.guid()]).collect();
    let (s1, s2, s3, s4, s5, s6) = (store.clone(), store.clone(), store.clone(), store.clone(), store.clone(), store.clone());
    let (e1, e2, e3, e4, e5, e6) = (events.clone(), events.clone(), events.clone(), events.clone(), events.clone(), events.clone());
    let task = async move {
        // The start event (every parameter, as new).
        publish_events(&events, &store).await;
        futures::join!(
            serve(get, s1, e1, |st, r: srv::GetParameters_Request| srv::GetParameters_Response { values: r.names.iter().map(|n| to_parameter_value(&st.get(n))).collect() }),
            serve(set_, s2, e2, |st, r: srv::SetParameters_Request| srv::SetParameters_Response { results: st.set(&r.parameters) }),
            serve(atomic, s3, e3, |st, r: srv::SetParametersAtomically_Request| srv::SetParametersAtomically_Response { result: st.set_atomically(&r.parameters) }),
            serve(list, s4, e4, |st, r: srv::ListParameters_Request| srv::ListParameters_Response { result: st.list(&r.prefixes) }),
            serve(describe, s5, e5, |st, r: srv::DescribeParameters_Request| srv::DescribeParameters_Response { descriptors: r.names.iter().map(|n| st.describe(n)).collect() }),
            serve(types, s6, e6, |st, r: srv::GetParameterTypes_Request| srv::GetParameterTypes_Response { types: r.names.iter().map(|n| to_parameter_value(&st.get(n)).r#type).collect() }),
        );
    };
    Ok((task, readers, writers))
}

#[cfg(test)]
mod tests {
    use super::*;

    crate::node_parameters! {
        /// Parameters of a test node.
        pub struct EventParams {
            /// A live gain.
            pub gain: f64 = 0.5,
            /// A read-only rate.
            pub rate_hz: f64 = 50.0,
        }
    }

    impl NodeParameters for EventParams {
        fn validate(&self) -> Result<(), String> {
            if self.gain > 1.0 {
                return Err(format!("gain = {} must be at most 1", self.gain));
            }
            Ok(())
        }
    }

    fn double(v: f64) -> ParameterValue {
        ParameterValue { r#type: ParameterType::PARAMETER_DOUBLE, double_value: v, ..ParameterValue::default() }
    }

    /// rclcpp publishes every declared parameter as new when the node starts, and each
    /// accepted change as changed; a refused set publishes nothing.
    #[test]
    fn parameter_events_at_start_and_on_every_accepted_set() {
        let mut store = ParamStore::new("/ns/node", &EventParams::default(), &["gain"], |_| {});
        let start = store.take_events();
        assert_eq!(start.len(), 1);
        assert_eq!(start[0].node, "/ns/node");
        let mut names: Vec<&str> = start[0].new_parameters.iter().map(|p| p.name.as_str()).collect();
        names.sort();
        assert_eq!(names, ["gain", "rate_hz"]);
        assert!(start[0].changed_parameters.is_empty());
        assert!(store.take_events().is_empty(), "taken once");
        let ok = store.set(&[Parameter { name: "gain".into(), value: double(0.75) }]);
        assert!(ok[0].successful);
        let ev = store.take_events();
        assert_eq!(ev.len(), 1);
        assert_eq!(ev[0].changed_parameters.len(), 1);
        assert_eq!((ev[0].changed_parameters[0].name.as_str(), ev[0].changed_parameters[0].value.double_value), ("gain", 0.75));
        for refused in [store.set(&[Parameter { name: "gain".into(), value: double(2.0) }]), store.set(&[Parameter { name: "rate_hz".into(), value: double(10.0) }])] {
            assert!(!refused[0].successful);
        }
        assert!(store.take_events().is_empty(), "a refused set is no event");
        assert!(store.set_atomically(&[Parameter { name: "gain".into(), value: double(0.25) }]).successful);
        assert_eq!(store.take_events()[0].changed_parameters[0].value.double_value, 0.25);
    }

    /// rcl_interfaces/msg/ParameterDescriptor: `read_only` true means the parameter cannot
    /// be set while the node runs (`ros2 param describe` prints "Read only: true"). A live
    /// one describes as settable, the others as read-only, each with its doc text and type.
    #[test]
    fn describe_says_which_parameters_can_be_set_while_running() {
        let store = ParamStore::new("/ns/node", &EventParams::default(), &["gain"], |_| {});
        let gain = store.describe("gain");
        assert!(!gain.read_only, "{gain:?}");
        assert_eq!((gain.description.as_str(), gain.r#type), ("A live gain.", ParameterType::PARAMETER_DOUBLE));
        let rate = store.describe("rate_hz");
        assert!(rate.read_only, "{rate:?}");
        assert_eq!(rate.description, "A read-only rate.");
    }

    #[test]
    fn both_request_formats_are_recognised() {
        let req = srv::GetParameters_Request { names: vec!["use_sim_time".into(), "estimator.position_gain".into()] };
        let body = encode(&req);
        let (f, r) = decode_request::<srv::GetParameters_Request>(&body).unwrap();
        assert_eq!((f, r), (RequestFormat::FastDds, req.clone()));
        let mut cy = vec![7u8, 1, 2, 3, 4, 5, 6, 7, 42, 0, 0, 0, 0, 0, 0, 0];
        cy.extend_from_slice(&body);
        let (f, r) = decode_request::<srv::GetParameters_Request>(&cy).unwrap();
        assert_eq!(r, req);
        let RequestFormat::Cyclone(h) = f else { panic!("{f:?}") };
        let reply = encode_reply(f, &srv::GetParameters_Response::default());
        assert_eq!(&reply[..16], &h);
        // An empty list request: 16 bytes plain, 32 with the header.
        let empty = encode(&srv::ListParameters_Request::default());
        assert_eq!(decode_request::<srv::ListParameters_Request>(&empty).unwrap().0, RequestFormat::FastDds);
        let mut cy = vec![9u8; 16];
        cy.extend_from_slice(&empty);
        assert!(matches!(decode_request::<srv::ListParameters_Request>(&cy).unwrap().0, RequestFormat::Cyclone(_)));
        assert!(decode_request::<srv::GetParameters_Request>(&[1, 2, 3]).is_none());
    }

    /// rmw_fastrtps (rmw_request.cpp, rmw_response.cpp): the client names its reply reader
    /// with an unknown sequence number and takes a reply whose related identity is (that
    /// reader or its request writer, the sequence number its request was written with).
    #[test]
    fn a_reply_names_the_reply_reader_and_the_requests_own_sequence_number() {
        // GUIDs of one participant: entity kind 0x03 a writer, 0x04 a reader (RTPS 9.3.1.2).
        let writer = GUID::from_bytes([1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 0, 0, 1, 0x03]);
        let reader = GUID::from_bytes([1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 0, 0, 2, 0x04]);
        assert!(reader.entity_id.entity_kind.is_reader() && !writer.entity_id.entity_kind.is_reader());
        let seq = SequenceNumber::from(7i64);
        let fast = reply_identity(writer, seq, Some(SampleIdentity { writer_guid: reader, sequence_number: SequenceNumber::UNKNOWN }));
        assert_eq!((fast.writer_guid, fast.sequence_number), (reader, seq));
        let bare = reply_identity(writer, seq, None);
        assert_eq!((bare.writer_guid, bare.sequence_number), (writer, seq));
        let unknown = reply_identity(writer, seq, Some(SampleIdentity { writer_guid: GUID::GUID_UNKNOWN, sequence_number: SequenceNumber::UNKNOWN }));
        assert_eq!((unknown.writer_guid, unknown.sequence_number), (writer, seq));
    }
}
