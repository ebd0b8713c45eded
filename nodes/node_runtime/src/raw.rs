//! Readers and writers of serialized samples, bytes as they travel (ros2-client has none):
//! for services whose request format must be inspected, and for recording and replay.

use rustdds::bytes::Bytes;
use rustdds::no_key::{Decode, DefaultDecoder, DeserializerAdapter, SerializerAdapter};
use rustdds::RepresentationIdentifier as RI;

/// A sample's payload without its 4-byte encapsulation header, and the encoding it named.
#[derive(Clone, Debug)]
pub struct RawCdr {
    pub rep_id: RI,
    pub body: Bytes,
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

/// Decodes `bytes` as `T` (little-endian CDR) only if `T` accounts for all of them (up to
/// the trailing alignment padding some writers add).
pub fn decode_exact<T: serde::de::DeserializeOwned>(bytes: &[u8]) -> Option<T> {
    let (v, used) = cdr_encoding::from_bytes::<T, byteorder::LittleEndian>(bytes).ok()?;
    let rest = &bytes[used.min(bytes.len())..];
    (rest.len() < 4 && rest.iter().all(|b| *b == 0)).then_some(v)
}

pub fn encode<T: serde::Serialize>(v: &T) -> Vec<u8> {
    cdr_encoding::to_vec::<T, byteorder::LittleEndian>(v).expect("generated message types serialise")
}
