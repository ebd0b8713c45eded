//! The autopilot's clock mapped to ours with MAVLink `TIMESYNC`, as MAVROS's sys_time plugin
//! does (MAVLink common.xml, TIMESYNC: a request carries `tc1` = 0 and `ts1` = the sender's
//! time in ns; the answer carries `tc1` = the responder's time and `ts1` mirrored).
//!
//! An autopilot stamps what it sends with its boot clock (`time_boot_ms`): ArduPilot answers
//! `tc1` with its boot time in ns (`AP_HAL::micros64()` x 1000), and so does PX4. From one
//! exchange sent at our `ts1` and answered at our `now`, the offset ours − theirs is
//! `(ts1 + now) / 2 − tc1` (MAVROS: `(ts1 + now − 2·tc1) / 2`), exact when the two legs take
//! as long. An exchange whose round trip exceeds `max_rtt` (MAVROS: 10 ms) is refused. Of the
//! last `window` exchanges kept, the one with the shortest round trip gives the offset (the
//! NTP clock filter's rule: the shortest exchange has the least asymmetry), so the mapping
//! follows drift over a window and one slow exchange does not move it.
//!
//! Under lockstep "our time" is the game's `/clock`, and a round trip in which the clock did
//! not move (0 ns) is exact when the autopilot answered at the step the request was sent in;
//! answered a step later it reads one step early, never late (our clock cannot run ahead of
//! the plant's). So among equally short exchanges the later offset wins, and lockstep
//! (`window` 0) keeps the best exchange of the whole run: once an exact one is in, the
//! mapping is exact for good.
//!
//! The autopilot's own requests (ArduPilot sends one every 10 s unasked) are answered with
//! our time, as MAVROS answers them.

use std::collections::VecDeque;

use mavlink::dialects::common::TIMESYNC_DATA;

/// One accepted exchange.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Exchange {
    rtt_ns: i64,
    offset_ns: i64,
}

/// The mapping from the autopilot's boot clock to ours.
#[derive(Clone, Debug)]
pub struct BootClock {
    period_s: f64,
    max_rtt_ns: i64,
    window: usize,
    next_request: f64,
    /// Our `ts1` of the requests not yet answered (the newest few).
    pending: VecDeque<i64>,
    kept: VecDeque<Exchange>,
    /// `window` 0: the best exchange so far (shortest round trip, then latest offset).
    best: Option<Exchange>,
    refused: u64,
}

/// What an incoming TIMESYNC was.
#[derive(Clone, Debug, PartialEq)]
pub enum Timesync {
    /// The autopilot asks: send this answer.
    Answer(TIMESYNC_DATA),
    /// An answer to one of our requests, kept (its round trip, ns).
    Kept { rtt_ns: i64 },
    /// An answer refused: too slow, from the future, or to no request of ours.
    Refused(&'static str),
}

const PENDING: usize = 16;

/// The better of two exchanges: the shorter round trip, then the later offset.
fn better(a: Exchange, b: Exchange) -> Exchange {
    if (b.rtt_ns, -(b.offset_ns as i128)) < (a.rtt_ns, -(a.offset_ns as i128)) {
        b
    } else {
        a
    }
}

impl BootClock {
    /// `rate_hz` requests a second (0: none, and the autopilot's clock is taken as ours),
    /// `max_rtt_s` the slowest exchange kept, `window` the last exchanges the offset is chosen
    /// from (0: every exchange of the run, for lockstep).
    pub fn new(rate_hz: f64, max_rtt_s: f64, window: usize) -> BootClock {
        BootClock {
            period_s: if rate_hz > 0.0 { 1.0 / rate_hz } else { f64::INFINITY },
            max_rtt_ns: (max_rtt_s * 1e9).round() as i64,
            window,
            best: None,
            next_request: f64::NEG_INFINITY,
            pending: VecDeque::new(),
            kept: VecDeque::new(),
            refused: 0,
        }
    }

    /// Whether the clocks are mapped by TIMESYNC at all (a rate above 0).
    pub fn enabled(&self) -> bool {
        self.period_s.is_finite()
    }

    /// Our request, when one is due at `now` (s; `now_ns` the same instant in ns). Until an
    /// exchange is kept, every call asks: in lockstep our clock stands still while the plant
    /// waits for the step that needs the mapping, so a period would never come round.
    pub fn request(&mut self, now: f64, now_ns: i64) -> Option<TIMESYNC_DATA> {
        let mapped = self.kept.len() + usize::from(self.best.is_some()) > 0;
        if !self.enabled() || (mapped && now < self.next_request) {
            return None;
        }
        self.next_request = now + self.period_s;
        if self.pending.len() == PENDING {
            self.pending.pop_front();
        }
        self.pending.push_back(now_ns);
        Some(TIMESYNC_DATA { tc1: 0, ts1: now_ns })
    }

    /// An incoming TIMESYNC at our `now_ns`.
    pub fn receive(&mut self, m: &TIMESYNC_DATA, now_ns: i64) -> Timesync {
        if m.tc1 == 0 {
            return Timesync::Answer(TIMESYNC_DATA { tc1: now_ns, ts1: m.ts1 });
        }
        let Some(i) = self.pending.iter().position(|&ts| ts == m.ts1) else {
            self.refused += 1;
            return Timesync::Refused("answers no request of ours");
        };
        self.pending.remove(i);
        let rtt_ns = now_ns - m.ts1;
        if rtt_ns < 0 {
            self.refused += 1;
            return Timesync::Refused("answered before it was sent");
        }
        if rtt_ns > self.max_rtt_ns {
            self.refused += 1;
            return Timesync::Refused("round trip above max_rtt");
        }
        // (ts1 + now) / 2 − tc1, in i128 so no stamp can overflow it.
        let offset_ns = ((i128::from(m.ts1) + i128::from(now_ns)) / 2 - i128::from(m.tc1)).clamp(i128::from(i64::MIN), i128::from(i64::MAX)) as i64;
        let e = Exchange { rtt_ns, offset_ns };
        if self.window == 0 {
            self.best = Some(self.best.map_or(e, |b| better(b, e)));
        } else {
            if self.kept.len() == self.window {
                self.kept.pop_front();
            }
            self.kept.push_back(e);
        }
        Timesync::Kept { rtt_ns }
    }

    /// Ours − theirs, ns, once an exchange was kept (0 when TIMESYNC is off).
    pub fn offset_ns(&self) -> Option<i64> {
        if !self.enabled() {
            return Some(0);
        }
        if self.window == 0 {
            return self.best.map(|e| e.offset_ns);
        }
        self.kept.iter().copied().reduce(better).map(|e| e.offset_ns)
    }

    /// An autopilot stamp (`time_boot_ms`) on our clock, ns.
    pub fn ours_ns(&self, boot_ms: u32) -> Option<i64> {
        self.offset_ns().map(|o| (i64::from(boot_ms) * 1_000_000).saturating_add(o))
    }

    /// Our time (ns) as the autopilot's `time_boot_ms` (0 before its boot).
    pub fn boot_ms(&self, ours_ns: i64) -> Option<u32> {
        self.offset_ns().map(|o| (ours_ns.saturating_sub(o) as f64 / 1e6).round().clamp(0.0, f64::from(u32::MAX)) as u32)
    }

    /// Answers refused so far.
    pub fn refused(&self) -> u64 {
        self.refused
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An autopilot booted `boot_ns` before our epoch answers at its clock: its time is ours
    /// plus `boot_ns`.
    fn answer(req: &TIMESYNC_DATA, at_ours_ns: i64, boot_ns: i64) -> TIMESYNC_DATA {
        TIMESYNC_DATA { tc1: at_ours_ns + boot_ns, ts1: req.ts1 }
    }

    #[test]
    fn a_symmetric_exchange_gives_the_exact_offset() {
        let mut c = BootClock::new(10.0, 0.010, 8);
        assert_eq!(c.offset_ns(), None, "no mapping before an exchange");
        let boot = 37_123_000_000; // the autopilot booted 37.123 s before our zero
        let req = c.request(1.0, 1_000_000_000).unwrap();
        assert_eq!(req.tc1, 0);
        // Out 2 ms, back 2 ms: answered at our 1.002 s, received at 1.004 s.
        assert_eq!(c.receive(&answer(&req, 1_002_000_000, boot), 1_004_000_000), Timesync::Kept { rtt_ns: 4_000_000 });
        assert_eq!(c.offset_ns(), Some(-boot));
        // Its LOCAL_POSITION_NED stamped 38.623 s after its boot is our 1.5 s.
        assert_eq!(c.ours_ns(38_623), Some(1_500_000_000));
        assert_eq!(c.boot_ms(1_500_000_000), Some(38_623));
    }

    #[test]
    fn slow_late_and_unknown_answers_are_refused() {
        let mut c = BootClock::new(10.0, 0.010, 8);
        let req = c.request(0.0, 0).unwrap();
        assert!(matches!(c.receive(&answer(&req, 6_000_000, 5), 12_000_000), Timesync::Refused(_)), "12 ms round trip > 10 ms");
        assert!(matches!(c.receive(&TIMESYNC_DATA { tc1: 9, ts1: 424_242 }, 1), Timesync::Refused(_)), "no such request");
        assert_eq!(c.offset_ns(), None);
        assert_eq!(c.refused(), 2);
    }

    #[test]
    fn the_shortest_round_trip_of_the_window_wins() {
        let mut c = BootClock::new(1000.0, 0.010, 3);
        let boot = 5_000_000_000;
        // Asymmetric slow exchange: out 1 ms, back 7 ms -> the offset is 3 ms off.
        let r1 = c.request(0.0, 0).unwrap();
        c.receive(&answer(&r1, 1_000_000, boot), 8_000_000);
        assert_eq!(c.offset_ns(), Some(-boot + 3_000_000));
        // A 2 ms symmetric one is exact and wins.
        let r2 = c.request(0.01, 10_000_000).unwrap();
        c.receive(&answer(&r2, 11_000_000, boot), 12_000_000);
        assert_eq!(c.offset_ns(), Some(-boot));
        // Two more slow ones: the window holds its last 3, r2 among them.
        for k in 2..4 {
            let t = k * 10_000_000;
            let r = c.request(t as f64 * 1e-9, t).unwrap();
            c.receive(&answer(&r, t + 1_000_000, boot), t + 8_000_000);
        }
        assert_eq!(c.offset_ns(), Some(-boot));
        let t = 40_000_000;
        let r = c.request(0.04, t).unwrap();
        c.receive(&answer(&r, t + 1_000_000, boot), t + 8_000_000);
        assert_eq!(c.offset_ns(), Some(-boot + 3_000_000), "r2 left the window");
    }

    /// Lockstep: our clock is the game's and stands still within a step. An answer given one
    /// step later but received before our clock moved reads one step early; the exact one
    /// (answered in the step it was sent) wins over it.
    #[test]
    fn in_lockstep_the_exact_zero_round_trip_answer_wins() {
        let step = 50_000_000;
        let boot = 12_345_000_000;
        let mut c = BootClock::new(1000.0, 0.010, 0);
        let r1 = c.request(1.0, 20 * step).unwrap();
        c.receive(&answer(&r1, 21 * step, boot), 20 * step); // answered a step later
        assert_eq!(c.offset_ns(), Some(-boot - step));
        let r2 = c.request(1.05, 21 * step).unwrap();
        c.receive(&answer(&r2, 21 * step, boot), 21 * step); // answered in its step
        assert_eq!(c.offset_ns(), Some(-boot));
        let r3 = c.request(1.1, 22 * step).unwrap();
        c.receive(&answer(&r3, 23 * step, boot), 22 * step);
        assert_eq!(c.offset_ns(), Some(-boot), "a later early answer does not displace the exact one");
        for k in 0..100 {
            let r = c.request(2.0 + f64::from(k), (40 + i64::from(k)) * step).unwrap();
            c.receive(&answer(&r, (41 + i64::from(k)) * step, boot), (40 + i64::from(k)) * step);
        }
        assert_eq!(c.offset_ns(), Some(-boot), "window 0 keeps the best of the whole run");
    }

    #[test]
    fn the_autopilots_requests_are_answered_with_our_time() {
        let mut c = BootClock::new(10.0, 0.010, 8);
        assert_eq!(c.receive(&TIMESYNC_DATA { tc1: 0, ts1: 777 }, 123_456), Timesync::Answer(TIMESYNC_DATA { tc1: 123_456, ts1: 777 }));
    }

    #[test]
    fn requests_go_at_the_rate_once_mapped_and_none_when_off() {
        let mut c = BootClock::new(2.0, 0.010, 8);
        let r = c.request(0.0, 0).unwrap();
        assert!(c.request(0.0, 0).is_some(), "not mapped yet: asks at every call, even with the clock standing still");
        c.receive(&answer(&r, 0, 7_000_000), 0);
        assert!(c.request(0.3, 300_000_000).is_none(), "mapped: at the rate");
        assert!(c.request(0.5, 500_000_000).is_some());
        let mut off = BootClock::new(0.0, 0.010, 8);
        assert!(off.request(0.0, 0).is_none());
        assert_eq!(off.offset_ns(), Some(0), "off: the autopilot's clock is taken as ours");
    }
}
