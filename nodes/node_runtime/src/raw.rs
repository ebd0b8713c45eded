//! Samples as they travel, bytes and all (ros2-client has no such endpoints): readers and
//! writers of raw CDR for services whose request format must be inspected (parameter
//! services), for recording (bag_recorder) and for replay (shepherd play, bag bench); the
//! mapping between ROS and DDS names; exact decoding.

use rustdds::bytes::Bytes;
use rustdds::no_key::{DataWriter, Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter, SimpleDataReader};
use rustdds::policy::{Durability, History, Reliability, ResourceLimits};
use rustdds::{DomainParticipant, QosPolicies, QosPolicyBuilder, RepresentationIdentifier as RI, TopicKind};

use crate::{dds_error, RuntimeError};

/// A sample's payload without its 4-byte encapsulation header, and the encoding it named.
#[derive(Clone, Debug)]
pub struct RawCdr {
    pub rep_id: RI,
    pub body: Bytes,
}

impl RawCdr {
    /// A little-endian plain CDR body.
    pub fn cdr_le(body: impl Into<Bytes>) -> RawCdr {
        RawCdr { rep_id: RI::CDR_LE, body: body.into() }
    }

    /// The serialized sample as rosbag2 stores it: the encapsulation header, then the body.
    pub fn to_serialized(&self) -> Vec<u8> {
        let mut data = Vec::with_capacity(4 + self.body.len());
        data.extend_from_slice(&self.rep_id.to_bytes());
        data.extend_from_slice(&[0, 0]);
        data.extend_from_slice(&self.body);
        data
    }

    /// The body of a stored serialized sample, if it is little-endian plain CDR (what ROS 2
    /// writes and what this project plays back).
    pub fn from_serialized(data: &[u8]) -> Option<RawCdr> {
        is_cdr_le(data).then(|| RawCdr::cdr_le(Bytes::copy_from_slice(&data[4..])))
    }
}

fn is_cdr_le(data: &[u8]) -> bool {
    data.len() >= 4 && data[..2] == [0, 1]
}

pub struct RawAdapter;

#[derive(Clone)]
pub struct RawDecoder;

const RAW_IDS: [RI; 4] = [RI::CDR_LE, RI::CDR_BE, RI::PL_CDR_LE, RI::PL_CDR_BE];

impl DeserializerAdapter<RawCdr> for RawAdapter {
    type Error = std::convert::Infallible;
    type Decoded = RawCdr;
    fn supported_encodings() -> &'static [RI] {
        &RAW_IDS
    }
    fn transform_decoded(d: RawCdr) -> RawCdr {
        d
    }
}

impl<'de> Decode<'de, RawCdr> for RawDecoder {
    type Error = std::convert::Infallible;
    fn decode_bytes(self, b: &'de [u8], enc: RI) -> Result<RawCdr, Self::Error> {
        Ok(RawCdr { rep_id: enc, body: Bytes::copy_from_slice(b) })
    }
}

impl DefaultDecoder<RawCdr> for RawAdapter {
    type Decoder = RawDecoder;
    const DECODER: RawDecoder = RawDecoder;
}

/// Writes little-endian plain CDR bodies.
impl SerializerAdapter<RawCdr> for RawAdapter {
    type Error = std::convert::Infallible;
    fn output_encoding() -> RI {
        RI::CDR_LE
    }
    fn to_bytes(v: &RawCdr) -> Result<Bytes, Self::Error> {
        Ok(v.body.clone())
    }
}

pub type RawReader = SimpleDataReader<RawCdr, RawAdapter>;
pub type RawWriter = DataWriter<RawCdr, RawAdapter>;

/// The QoS of a raw endpoint, as a bag records a topic's offered QoS.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EndpointQos {
    pub reliable: bool,
    pub transient_local: bool,
    /// Keep last `depth`; `None`: keep all.
    pub depth: Option<i32>,
    /// How many samples the cache may hold (RustDDS caps a keep-all cache at 64 unless
    /// told otherwise).
    pub max_samples: Option<i32>,
    /// How long a reliable write may block on a full window, ms.
    pub max_blocking_ms: u64,
}

impl EndpointQos {
    pub fn policies(&self) -> QosPolicies {
        let b = QosPolicyBuilder::new()
            .reliability(if self.reliable { Reliability::Reliable { max_blocking_time: rustdds::Duration::from_millis(self.max_blocking_ms as i64) } } else { Reliability::BestEffort })
            .durability(if self.transient_local { Durability::TransientLocal } else { Durability::Volatile })
            .history(match self.depth {
                Some(depth) => History::KeepLast { depth },
                None => History::KeepAll,
            });
        match self.max_samples {
            Some(n) => b.resource_limits(ResourceLimits { max_samples: n, max_instances: 1, max_samples_per_instance: n }).build(),
            None => b.build(),
        }
    }
}

/// A reader of raw samples of DDS topic `dds_topic` (e.g. `rt/arena/state`) of DDS type
/// `dds_type` (e.g. `shepherd_msgs::msg::dds_::ArenaState_`).
pub fn raw_reader(dp: &DomainParticipant, dds_topic: &str, dds_type: &str, qos: &QosPolicies) -> Result<RawReader, RuntimeError> {
    let topic = dp.create_topic(dds_topic.to_string(), dds_type.to_string(), qos, TopicKind::NoKey).map_err(dds_error(format!("cannot create the topic {dds_topic}")))?;
    dp.create_subscriber(qos).map_err(dds_error(format!("cannot create a subscriber for {dds_topic}")))?.create_simple_datareader_no_key::<RawCdr, RawAdapter>(&topic, Some(qos.clone())).map_err(dds_error(format!("cannot create a reader of {dds_topic}")))
}

/// A writer of raw samples; see [`raw_reader`].
pub fn raw_writer(dp: &DomainParticipant, dds_topic: &str, dds_type: &str, qos: &QosPolicies) -> Result<RawWriter, RuntimeError> {
    let topic = dp.create_topic(dds_topic.to_string(), dds_type.to_string(), qos, TopicKind::NoKey).map_err(dds_error(format!("cannot create the topic {dds_topic}")))?;
    dp.create_publisher(qos).map_err(dds_error(format!("cannot create a publisher for {dds_topic}")))?.create_datawriter_no_key::<RawCdr, RawAdapter>(&topic, Some(qos.clone())).map_err(dds_error(format!("cannot create a writer of {dds_topic}")))
}

/// `pkg/msg/Type` -> `pkg::msg::dds_::Type_` (how ROS 2 names types on DDS).
pub fn dds_type_name(ros: &str) -> Option<String> {
    let mut p = ros.split('/');
    let (pkg, kind, name) = (p.next()?, p.next()?, p.next()?);
    (p.next().is_none() && !pkg.is_empty() && !name.is_empty()).then(|| format!("{pkg}::{kind}::dds_::{name}_"))
}

/// `pkg::msg::dds_::Type_` -> `pkg/msg/Type`.
pub fn ros_type_name(dds: &str) -> Option<String> {
    let mut parts = dds.split("::");
    let (pkg, kind, dds_, name) = (parts.next()?, parts.next()?, parts.next()?, parts.next()?);
    (dds_ == "dds_" && parts.next().is_none()).then(|| format!("{pkg}/{kind}/{}", name.trim_end_matches('_')))
}

/// `/arena/state` -> `rt/arena/state` (how ROS 2 names topics on DDS).
pub fn dds_topic_name(ros: &str) -> String {
    format!("rt{ros}")
}

/// Decodes `bytes` as `T` (little-endian CDR) only if `T` accounts for all of them (up to
/// the trailing alignment padding some writers add).
pub fn decode_exact<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    let (v, used) = cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(bytes).ok()?;
    let rest = &bytes[used.min(bytes.len())..];
    (rest.len() < 4 && rest.iter().all(|b| *b == 0)).then_some(v)
}

/// Decodes a stored serialized sample (encapsulation header + little-endian CDR body) as `T`.
pub fn decode_serialized<T: serde::de::DeserializeOwned>(data: &[u8]) -> Option<T> {
    if is_cdr_le(data) {
        decode_exact(&data[4..])
    } else {
        None
    }
}

pub fn encode<T: serde::Serialize>(v: &T) -> Vec<u8> {
    cdr_encoding::to_vec::<T, byteorder::LittleEndian>(v).expect("generated message types serialise")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_names_both_ways() {
        assert_eq!(dds_type_name("nav_msgs/msg/Odometry").as_deref(), Some("nav_msgs::msg::dds_::Odometry_"));
        assert_eq!(ros_type_name("nav_msgs::msg::dds_::Odometry_").as_deref(), Some("nav_msgs/msg/Odometry"));
        assert_eq!(dds_type_name("Odometry"), None);
        assert_eq!(ros_type_name("Odometry_"), None);
        assert_eq!(dds_topic_name("/arena/state"), "rt/arena/state");
    }

    #[test]
    fn serialized_samples_round_trip() {
        let raw = RawCdr::cdr_le(vec![1u8, 2, 3, 4]);
        let data = raw.to_serialized();
        assert_eq!(data, vec![0, 1, 0, 0, 1, 2, 3, 4]);
        assert_eq!(RawCdr::from_serialized(&data).unwrap().body.as_ref(), &[1, 2, 3, 4]);
        assert!(RawCdr::from_serialized(&[0, 0, 0, 0, 1]).is_none(), "big-endian is not played");
        assert_eq!(decode_serialized::<u32>(&[0, 1, 0, 0, 7, 0, 0, 0]), Some(7));
        assert_eq!(decode_serialized::<u32>(&[0, 1, 0]), None);
    }
}
