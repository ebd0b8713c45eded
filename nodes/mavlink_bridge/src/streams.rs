//! What the bridge asks the autopilot to stream, and asks again when a stream stops.
//!
//! An ArduPilot sends nothing but its heartbeat until asked (ArduCopter's stream-group rates,
//! `SRn_*`, default to 0 on every port, and `ATTITUDE_QUATERNION` and `EXTENDED_SYS_STATE`
//! are in no group), so on link-up the bridge sends `MAV_CMD_SET_MESSAGE_INTERVAL` for each
//! message it reads. An autopilot that refuses the command (any `COMMAND_ACK` other than
//! ACCEPTED), or leaves it unanswered `tries` times, is asked with `REQUEST_DATA_STREAM`
//! for the groups instead (`POSITION`: `LOCAL_POSITION_NED`; `EXTRA1`: `ATTITUDE`, which
//! the bridge takes in place of `ATTITUDE_QUATERNION`; `EXTENDED_STATUS`: `SYS_STATUS`);
//! `EXTENDED_SYS_STATE` has no group, and landed then comes from the height. A stream not
//! heard for `stale_s` (at least five intervals) is asked for again, once per `retry_s`.
//! Pure: times are the bridge's clock, seconds.

use mavlink::dialects::common::{MavCmd, COMMAND_LONG_DATA};

use crate::wire::MavMessage;

pub use crate::wire::ids;

/// A stream the bridge needs: the message ids that serve (the first is asked for), at what
/// interval, and the data-stream group that carries one of them.
#[derive(Debug, Clone)]
struct Want {
    ids: &'static [u32],
    interval_s: f64,
    group: Option<u8>,
    heard: Option<f64>,
    asked: Option<f64>,
    tries: u32,
}

/// The bridge's stream requests to one autopilot.
#[derive(Debug, Clone)]
pub struct StreamRequests {
    wants: Vec<Want>,
    /// SET_MESSAGE_INTERVAL refused or unanswered: ask by data-stream groups.
    by_groups: bool,
    retry_s: f64,
    stale_s: f64,
    tries: u32,
}

/// `MAV_DATA_STREAM_*` ids (MAVLink common.xml).
mod group {
    pub const EXTENDED_STATUS: u8 = 2;
    pub const POSITION: u8 = 6;
    pub const EXTRA1: u8 = 10;
}

impl StreamRequests {
    /// Position and attitude at `rate_hz` (in lockstep, the control rate: one sample per
    /// step), landed state at the same rate, battery at 1 Hz.
    pub fn new(rate_hz: f64, retry_s: f64, stale_s: f64) -> Self {
        let w = |ids: &'static [u32], interval_s: f64, group: Option<u8>| Want { ids, interval_s, group, heard: None, asked: None, tries: 0 };
        let dt = 1.0 / rate_hz;
        StreamRequests {
            wants: vec![
                w(&[ids::LOCAL_POSITION_NED], dt, Some(group::POSITION)),
                w(&[ids::ATTITUDE_QUATERNION, ids::ATTITUDE], dt, Some(group::EXTRA1)),
                w(&[ids::EXTENDED_SYS_STATE], dt, None),
                w(&[ids::SYS_STATUS], 1.0, Some(group::EXTENDED_STATUS)),
            ],
            by_groups: false,
            retry_s,
            stale_s,
            tries: 3,
        }
    }

    /// A message `id` came in at `now`.
    pub fn heard(&mut self, id: u32, now: f64) {
        for w in self.wants.iter_mut().filter(|w| w.ids.contains(&id)) {
            w.heard = Some(now);
            w.tries = 0;
        }
    }

    /// The autopilot refused `MAV_CMD_SET_MESSAGE_INTERVAL`.
    pub fn refused(&mut self) {
        if !self.by_groups {
            log::warn!("the autopilot refused MAV_CMD_SET_MESSAGE_INTERVAL: asking with REQUEST_DATA_STREAM");
            self.by_groups = true;
            self.wants.iter_mut().for_each(|w| w.asked = None);
        }
    }

    /// Whether the requests now go by data-stream groups.
    pub fn by_groups(&self) -> bool {
        self.by_groups
    }

    /// The requests due at `now` for the autopilot `target` (system, component).
    pub fn due(&mut self, now: f64, target: (u8, u8)) -> Vec<MavMessage> {
        let (retry, stale) = (self.retry_s, self.stale_s);
        let mut out = Vec::new();
        let mut groups: Vec<(u8, f64)> = Vec::new();
        let mut unanswered = false;
        for w in &mut self.wants {
            let quiet = w.heard.is_none_or(|h| now - h > stale.max(5.0 * w.interval_s));
            if !quiet || w.asked.is_some_and(|a| now - a < retry) {
                continue;
            }
            if self.by_groups {
                if let Some(g) = w.group {
                    groups.push((g, 1.0 / w.interval_s));
                    w.asked = Some(now);
                }
                continue;
            }
            if w.tries >= self.tries {
                unanswered = true;
                continue;
            }
            match (w.asked, w.heard) {
                (None, None) => log::info!("asking the autopilot for message {} every {:.0} ms", w.ids[0], w.interval_s * 1e3),
                _ => log::warn!("message {} stopped coming: asking the autopilot again", w.ids[0]),
            }
            w.asked = Some(now);
            w.tries += 1;
            out.push(interval_request(w.ids[0], w.interval_s, target));
        }
        if unanswered && !self.by_groups {
            log::warn!("MAV_CMD_SET_MESSAGE_INTERVAL asked {} times without the stream coming: asking with REQUEST_DATA_STREAM", self.tries);
            self.by_groups = true;
            self.wants.iter_mut().for_each(|w| w.asked = None);
            return self.due(now, target);
        }
        groups.sort_by_key(|g| g.0);
        groups.dedup_by_key(|g| g.0);
        out.extend(groups.into_iter().map(|(g, hz)| stream_request(g, hz, target)));
        out
    }
}

/// `MAV_CMD_SET_MESSAGE_INTERVAL` for message `id` every `interval_s`.
pub fn interval_request(id: u32, interval_s: f64, target: (u8, u8)) -> MavMessage {
    MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
        param1: id as f32,
        param2: (interval_s * 1e6).round() as f32,
        param3: 0.0,
        param4: 0.0,
        param5: 0.0,
        param6: 0.0,
        param7: 0.0,
        command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
        target_system: target.0,
        target_component: target.1,
        confirmation: 0,
    })
}

/// `REQUEST_DATA_STREAM` for `MAV_DATA_STREAM` group `group` at `rate_hz` (rounded, at least 1).
#[allow(deprecated)]
pub fn stream_request(group: u8, rate_hz: f64, target: (u8, u8)) -> MavMessage {
    use mavlink::dialects::common::{MavDataStream, REQUEST_DATA_STREAM_DATA};
    let req_stream_id = match group {
        group::EXTENDED_STATUS => MavDataStream::MAV_DATA_STREAM_EXTENDED_STATUS,
        group::POSITION => MavDataStream::MAV_DATA_STREAM_POSITION,
        group::EXTRA1 => MavDataStream::MAV_DATA_STREAM_EXTRA1,
        _ => MavDataStream::MAV_DATA_STREAM_ALL,
    };
    MavMessage::REQUEST_DATA_STREAM(REQUEST_DATA_STREAM_DATA { req_message_rate: rate_hz.round().clamp(1.0, f64::from(u16::MAX)) as u16, target_system: target.0, target_component: target.1, req_stream_id, start_stop: 1 })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn asked(msgs: &[MavMessage]) -> Vec<(u32, f32)> {
        msgs.iter()
            .filter_map(|m| match m {
                MavMessage::COMMAND_LONG(c) if c.command == MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL => Some((c.param1 as u32, c.param2)),
                _ => None,
            })
            .collect()
    }

    #[test]
    #[allow(deprecated)]
    fn streams_are_asked_for_again_when_they_stop_and_by_group_when_refused() {
        let mut s = StreamRequests::new(50.0, 1.0, 1.0);
        // Link-up: every message at its interval (50 Hz is 20,000 us), to the autopilot's ids.
        let first = s.due(10.0, (7, 1));
        assert_eq!(asked(&first), [(32, 20_000.0), (31, 20_000.0), (245, 20_000.0), (1, 1_000_000.0)]);
        assert!(first.iter().all(|m| matches!(m, MavMessage::COMMAND_LONG(c) if (c.target_system, c.target_component) == (7, 1))));
        assert!(s.due(10.5, (7, 1)).is_empty(), "not again within retry_s");
        // Position and attitude (as ATTITUDE) come; the landed state and battery do not.
        for k in 0..100 {
            let t = 10.6 + 0.02 * f64::from(k);
            s.heard(ids::LOCAL_POSITION_NED, t);
            s.heard(ids::ATTITUDE, t);
        }
        assert_eq!(asked(&s.due(12.5, (7, 1))), [(245, 20_000.0), (1, 1_000_000.0)], "the silent ones again");
        // Position stops: asked again once it has been quiet for stale_s.
        s.heard(ids::EXTENDED_SYS_STATE, 12.6);
        s.heard(ids::SYS_STATUS, 12.6);
        assert!(asked(&s.due(12.9, (7, 1))).is_empty());
        assert_eq!(asked(&s.due(13.7, (7, 1)))[..1], [(32, 20_000.0)]);
        // Refused: the groups instead, each once, at the rates wanted.
        s.refused();
        let groups: Vec<(u8, u16)> = s
            .due(13.8, (7, 1))
            .iter()
            .filter_map(|m| match m {
                MavMessage::REQUEST_DATA_STREAM(r) => Some((r.req_stream_id as u8, r.req_message_rate)),
                _ => None,
            })
            .collect();
        assert_eq!(groups, [(6, 50), (10, 50)], "POSITION and EXTRA1, the quiet ones with a group");
    }

    #[test]
    fn unanswered_interval_requests_fall_back_to_groups() {
        let mut s = StreamRequests::new(50.0, 1.0, 1.0);
        for k in 0..3 {
            assert_eq!(asked(&s.due(f64::from(k) * 1.5, (1, 1))).len(), 4, "try {k}");
        }
        let fourth = s.due(4.5, (1, 1));
        assert!(asked(&fourth).is_empty() && fourth.len() == 3 && s.by_groups(), "three unanswered tries, then the groups: {fourth:?}");
    }
}
