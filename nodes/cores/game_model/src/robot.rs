//! Ground robot ("sheep") as a Dubins car with a rotation-countdown stack (paper eqs. 7-8,
//! Fig. 2), integrated exactly: between events the heading rate is constant, so every
//! segment is a straight line, a circular arc, or a turn in place, and positions and their
//! time integrals (for the periodic mean state, eq. 10) are closed-form.

use nalgebra::Vector2;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

use crate::rng::SimRng;
use crate::rules::{ExitRule, GroundRobotRules, Timers, TopTouchTurn, TriggerDuringTurn};

/// Where a robot is in the game.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RobotStatus {
    /// Driving in the arena.
    Active,
    /// Crossed the green edge (scored).
    Herded,
    /// Left by another edge and was removed.
    Lost,
    /// Reached another edge and stopped there (paper preset).
    Stalled,
}

impl RobotStatus {
    pub fn in_arena(self) -> bool {
        matches!(self, RobotStatus::Active | RobotStatus::Stalled)
    }
    pub fn code(self) -> u8 {
        match self {
            RobotStatus::Active => 0,
            RobotStatus::Herded => 1,
            RobotStatus::Lost => 2,
            RobotStatus::Stalled => 3,
        }
    }
    pub fn from_code(c: u8) -> Option<RobotStatus> {
        Some(match c {
            0 => RobotStatus::Active,
            1 => RobotStatus::Herded,
            2 => RobotStatus::Lost,
            3 => RobotStatus::Stalled,
            _ => return None,
        })
    }
}

/// What a rotation on the stack comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TurnKind {
    /// 180 deg: the timer, a head touch or a bumper.
    #[default]
    Reversal,
    /// 45 deg: a top touch.
    TopTouch,
}

/// One pending rotation: time left at omega0, its sign and what it comes from.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rotation {
    pub remaining: f64,
    pub direction: f64,
    #[serde(default)]
    pub kind: TurnKind,
}

const STACK_CAPACITY: usize = 8;

/// The rotation countdown stack t_turn (eq. 8, Fig. 2). Commands run first in, first out;
/// t_turn is the sum of what is left. Consecutive commands of the same sign merge, which
/// is the same motion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TurnStack {
    items: [Rotation; STACK_CAPACITY],
    len: usize,
}

impl Default for TurnStack {
    fn default() -> Self {
        TurnStack { items: [Rotation { remaining: 0.0, direction: 0.0, kind: TurnKind::Reversal }; STACK_CAPACITY], len: 0 }
    }
}

impl TurnStack {
    /// t_turn of eq. 8: the total time of unfinished rotation.
    pub fn t_turn(&self) -> f64 {
        self.items[..self.len].iter().map(|r| r.remaining).sum()
    }
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
    pub fn front(&self) -> Option<Rotation> {
        (self.len > 0).then(|| self.items[0])
    }
    pub fn rotations(&self) -> &[Rotation] {
        &self.items[..self.len]
    }
    pub fn clear(&mut self) {
        self.len = 0;
    }
    /// Pushes a reversal-kind rotation of `duration` seconds in `direction`.
    pub fn push(&mut self, duration: f64, direction: f64) {
        self.push_kind(duration, direction, TurnKind::Reversal)
    }

    /// Pushes a rotation of `duration` seconds in `direction` coming from `kind`.
    pub fn push_kind(&mut self, duration: f64, direction: f64, kind: TurnKind) {
        if duration <= 0.0 {
            return;
        }
        if self.len > 0 && self.items[self.len - 1].direction == direction && self.items[self.len - 1].kind == kind {
            self.items[self.len - 1].remaining += duration;
        } else if self.len < STACK_CAPACITY {
            self.items[self.len] = Rotation { remaining: duration, direction, kind };
            self.len += 1;
        } else {
            // Eight alternating commands pending is far beyond any game; fold the newest
            // into the last so t_turn stays right.
            self.items[self.len - 1].remaining += duration;
        }
    }
    fn consume_front(&mut self, dt: f64) {
        if self.len == 0 {
            return;
        }
        self.items[0].remaining -= dt;
        if self.items[0].remaining <= 1e-12 {
            self.items.copy_within(1..self.len, 0);
            self.len -= 1;
        }
    }
}

/// Time integrals over an advance, for periodic mean states (eq. 10).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Integrals {
    pub duration: f64,
    /// Integral of position over time, m s.
    pub position: Vector2<f64>,
    /// Integral of the heading unit vector over time, s.
    pub direction: Vector2<f64>,
}

impl Integrals {
    pub fn add(&mut self, o: &Integrals) {
        self.duration += o.duration;
        self.position += o.position;
        self.direction += o.direction;
    }
}

/// A ground robot's full state.
#[derive(Clone, Debug, PartialEq)]
pub struct GroundRobot {
    pub id: usize,
    pub pos: Vector2<f64>,
    /// Heading as a unit vector (cos theta, sin theta).
    dir: Vector2<f64>,
    pub turns: TurnStack,
    pub status: RobotStatus,
    /// Current heading rate of the noise burst in progress, rad/s (eq. 7's nu).
    noise_rate: f64,
    /// Next global time at which the reversal timer fires (eq. 1).
    next_reversal: f64,
    /// Next global time at which a noise burst starts or ends.
    next_noise_change: f64,
    /// Whether a noise burst is in progress.
    noise_active: bool,
    /// Per-robot timers: start of the next burst (start to start).
    next_noise_start: f64,
    /// Per-robot timers: the reversal is due and waits for a burst or a top touch to end.
    reversal_due: bool,
    /// False for the noise-free copies that planners and estimators predict with.
    pub noisy: bool,
    rng: SimRng,
}

/// Complex product of unit vectors (rotation composition).
#[inline]
fn rotate(u: Vector2<f64>, z: (f64, f64)) -> Vector2<f64> {
    Vector2::new(u.x * z.0 - u.y * z.1, u.x * z.1 + u.y * z.0)
}

/// For a rotation by phi at constant rate over a unit time: E = e^{i phi},
/// F = int_0^1 e^{i phi s} ds, G = int_0^1 (1-s) e^{i phi s} ds.
#[inline]
fn arc_factors(phi: f64) -> ((f64, f64), (f64, f64), (f64, f64)) {
    if phi == 0.0 {
        return ((1.0, 0.0), (1.0, 0.0), (0.5, 0.0));
    }
    if phi.abs() < 0.5 {
        // Taylor series; truncation error below 1e-10 for |phi| < 0.5.
        let p2 = phi * phi;
        let e = (
            1.0 - p2 / 2.0 * (1.0 - p2 / 12.0 * (1.0 - p2 / 30.0 * (1.0 - p2 / 56.0 * (1.0 - p2 / 90.0)))),
            phi * (1.0 - p2 / 6.0 * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0 * (1.0 - p2 / 72.0)))),
        );
        let f = (
            1.0 - p2 / 6.0 * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0 * (1.0 - p2 / 72.0 * (1.0 - p2 / 110.0)))),
            phi / 2.0 * (1.0 - p2 / 12.0 * (1.0 - p2 / 30.0 * (1.0 - p2 / 56.0 * (1.0 - p2 / 90.0)))),
        );
        let g = (
            0.5 * (1.0 - p2 / 12.0 * (1.0 - p2 / 30.0 * (1.0 - p2 / 56.0 * (1.0 - p2 / 90.0)))),
            phi / 6.0 * (1.0 - p2 / 20.0 * (1.0 - p2 / 42.0 * (1.0 - p2 / 72.0 * (1.0 - p2 / 110.0)))),
        );
        return (e, f, g);
    }
    let (s, c) = phi.sin_cos();
    let e = (c, s);
    let f = (s / phi, (1.0 - c) / phi);
    // G = (1 + i phi - e^{i phi}) / phi^2
    let g = ((1.0 - c) / (phi * phi), (phi - s) / (phi * phi));
    (e, f, g)
}

/// Wraps an angle to [0, 2 pi).
pub fn wrap_2pi(a: f64) -> f64 {
    let w = a.rem_euclid(TAU);
    if w >= TAU {
        0.0
    } else {
        w
    }
}

/// Wraps an angle difference to (-pi, pi].
pub fn wrap_pi(a: f64) -> f64 {
    let w = wrap_2pi(a + PI) - PI;
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

impl GroundRobot {
    /// A robot at `pos` with `heading`, at global time `t`, in the state it would have at
    /// that time with no action applied: mid-reversal if the reversal timer fired less than
    /// a reversal ago (t >= Delta), with the noise schedule running.
    pub fn natural(id: usize, pos: Vector2<f64>, heading: f64, t: f64, rules: &GroundRobotRules, rng: SimRng) -> GroundRobot {
        let periods = (t / rules.reversal_interval).floor();
        let mut robot = GroundRobot {
            id,
            pos,
            dir: Vector2::new(heading.cos(), heading.sin()),
            turns: TurnStack::default(),
            status: RobotStatus::Active,
            noise_rate: 0.0,
            next_reversal: (periods + 1.0) * rules.reversal_interval,
            next_noise_change: 0.0,
            noise_active: false,
            next_noise_start: 0.0,
            reversal_due: false,
            noisy: true,
            rng,
        };
        robot.turns.push(rules.timer_reversal_left(t), rules.reversal_direction);
        let k = (t / rules.noise_interval).floor();
        let burst_start = k * rules.noise_interval;
        robot.next_noise_start = burst_start + rules.noise_interval;
        if t < burst_start + rules.noise_duration {
            robot.start_noise_burst(rules);
            robot.next_noise_change = burst_start + rules.noise_duration;
        } else {
            robot.next_noise_change = burst_start + rules.noise_interval;
        }
        robot
    }

    /// A noise-free copy, for prediction.
    pub fn noise_free(&self) -> GroundRobot {
        let mut r = self.clone();
        r.noisy = false;
        r.noise_rate = 0.0;
        r
    }

    pub fn heading(&self) -> f64 {
        wrap_2pi(self.dir.y.atan2(self.dir.x))
    }
    pub fn direction(&self) -> Vector2<f64> {
        self.dir
    }
    pub fn set_heading(&mut self, heading: f64) {
        self.dir = Vector2::new(heading.cos(), heading.sin());
    }
    pub fn is_turning(&self) -> bool {
        !self.turns.is_empty()
    }
    /// Velocity right now, m/s (zero while turning in place, eq. 7).
    pub fn velocity(&self, rules: &GroundRobotRules) -> Vector2<f64> {
        if self.status != RobotStatus::Active || self.is_turning() {
            Vector2::zeros()
        } else {
            self.dir * rules.speed
        }
    }
    pub fn next_reversal(&self) -> f64 {
        self.next_reversal
    }

    /// Time since the robot's last timer reversal started, s, in [0, Delta): the LUT's t
    /// axis for this robot. With the global schedule (eq. 1) it is t mod Delta; on the
    /// robot's own clock (firmware) it comes from its own next reversal, and a reversal that
    /// is due but waits (for a noise burst or a top touch to end) reads as just before Delta.
    pub fn time_in_period(&self, rules: &GroundRobotRules, t: f64) -> f64 {
        let period = rules.reversal_interval;
        match rules.timers {
            Timers::Global => t.rem_euclid(period),
            Timers::PerRobot => {
                let left = if self.reversal_due { 0.0 } else { self.next_reversal - t };
                (period - left).clamp(0.0, period * (1.0 - f64::EPSILON))
            }
        }
    }

    /// Sets the robot's own reversal clock so that at game time `t` it is `time_in_period`
    /// into its period: its next timer reversal comes `Delta - time_in_period` later. Global
    /// timers keep eq. 1's schedule, the same for every robot.
    pub fn set_time_in_period(&mut self, rules: &GroundRobotRules, t: f64, time_in_period: f64) {
        if rules.timers == Timers::PerRobot {
            self.next_reversal = t + (rules.reversal_interval - time_in_period).max(0.0);
            self.reversal_due = false;
        }
    }

    /// Whether the timer's reversal is due and waits for a noise burst or a top touch to end
    /// (firmware clocks).
    pub fn reversal_waiting(&self) -> bool {
        self.reversal_due
    }
    /// Turning in place after a top touch right now.
    pub fn top_touching(&self) -> bool {
        self.turns.front().is_some_and(|r| r.kind == TurnKind::TopTouch)
    }
    pub fn noise_active(&self) -> bool {
        self.noise_active
    }

    /// Ends a noise burst in progress early; the next one comes on schedule.
    fn cancel_noise(&mut self, rules: &GroundRobotRules) {
        if !self.noise_active {
            return;
        }
        self.noise_active = false;
        self.noise_rate = 0.0;
        self.next_noise_change = match rules.timers {
            Timers::Global => self.next_noise_change + (rules.noise_interval - rules.noise_duration),
            Timers::PerRobot => self.next_noise_start,
        };
    }

    fn start_noise_burst(&mut self, rules: &GroundRobotRules) {
        self.noise_active = true;
        if self.noisy && rules.noise_max_heading_change > 0.0 {
            let m = rules.noise_max_heading_change;
            self.noise_rate = self.rng.gen_range(-m..=m) / rules.noise_duration;
        } else {
            self.noise_rate = 0.0;
        }
    }

    /// Reversal by the global timer, delta_timer of eq. 1: pushes pi/omega0 (eq. 8).
    pub fn timer_reversal(&mut self, rules: &GroundRobotRules) {
        self.turns.push(rules.reversal_duration, rules.reversal_direction);
    }

    /// Head touch delta_head (eq. 5) or bumper: a reversal of pi/omega0 (eq. 8).
    /// Returns whether the robot accepted it.
    pub fn head_touch(&mut self, rules: &GroundRobotRules) -> bool {
        if self.status != RobotStatus::Active {
            return false;
        }
        match (rules.head_touch_during_turn, self.is_turning()) {
            (TriggerDuringTurn::Ignore, true) => return false,
            (TriggerDuringTurn::Interrupt, true) => self.turns.clear(),
            (TriggerDuringTurn::IgnoreWhileReversing, true) if !self.top_touching() => return false,
            (TriggerDuringTurn::IgnoreWhileReversing, true) => self.turns.clear(),
            _ => {}
        }
        self.turns.push(rules.reversal_duration, rules.reversal_direction);
        true
    }

    /// Top touch delta_top (eq. 6): a turn of pi/4, pi/(4 omega0) onto the stack (eq. 8).
    pub fn top_touch(&mut self, rules: &GroundRobotRules) -> bool {
        if self.status != RobotStatus::Active {
            return false;
        }
        match (rules.top_touch_during_turn, self.is_turning()) {
            (TriggerDuringTurn::Ignore, true) => return false,
            (TriggerDuringTurn::Interrupt, true) => self.turns.clear(),
            (TriggerDuringTurn::IgnoreWhileReversing, true) if !self.top_touching() => return false,
            (TriggerDuringTurn::IgnoreWhileReversing, true) => self.turns.clear(),
            _ => {}
        }
        if rules.top_touch_cancels_noise {
            self.cancel_noise(rules);
        }
        let direction = match rules.top_touch_turn {
            TopTouchTurn::Clockwise => -1.0,
            TopTouchTurn::WithReversal => rules.reversal_direction,
            TopTouchTurn::RandomSide => {
                if self.rng.gen_bool(0.5) {
                    1.0
                } else {
                    -1.0
                }
            }
        };
        self.turns.push_kind(rules.top_touch_duration(), direction, TurnKind::TopTouch);
        true
    }

    /// Advances the robot from global time `t0` to `t1` under eq. 7, firing the reversal
    /// timer and the noise schedule on the way. Returns the time integrals of the motion.
    /// A robot that is not `Active` does not move.
    pub fn advance(&mut self, rules: &GroundRobotRules, t0: f64, t1: f64) -> Integrals {
        let mut out = Integrals::default();
        let mut t = t0;
        while t < t1 {
            if self.status != RobotStatus::Active {
                let dt = t1 - t;
                out.duration += dt;
                out.position += self.pos * dt;
                out.direction += self.dir * dt;
                break;
            }
            let reversal_at = if self.reversal_due { f64::INFINITY } else { self.next_reversal };
            let mut end = t1.min(reversal_at).min(self.next_noise_change);
            let turning = self.turns.front();
            if let Some(r) = turning {
                end = end.min(t + r.remaining);
            }
            let dt = end - t;
            if dt > 0.0 {
                match turning {
                    Some(r) => {
                        let phi = r.direction * rules.turn_rate() * dt;
                        let (e, f, _) = arc_factors(phi);
                        out.direction += rotate(self.dir, f) * dt;
                        out.position += self.pos * dt;
                        self.dir = rotate(self.dir, e);
                        self.turns.consume_front(dt);
                    }
                    None => {
                        let phi = self.noise_rate * dt;
                        let (e, f, g) = arc_factors(phi);
                        let v = rules.speed;
                        out.position += self.pos * dt + rotate(self.dir, g) * (v * dt * dt);
                        out.direction += rotate(self.dir, f) * dt;
                        self.pos += rotate(self.dir, f) * (v * dt);
                        self.dir = rotate(self.dir, e);
                    }
                }
                // Keep the heading a unit vector despite rounding.
                let n = self.dir.norm();
                self.dir /= n;
                out.duration += dt;
            } else if let Some(r) = turning {
                // A remainder too small to move the clock: the turn is over.
                if t + r.remaining <= t {
                    self.turns.consume_front(r.remaining);
                }
            }
            t = end;
            match rules.timers {
                Timers::Global => {
                    if t >= self.next_reversal {
                        self.timer_reversal(rules);
                        self.next_reversal += rules.reversal_interval;
                    }
                    if t >= self.next_noise_change {
                        if self.noise_active && rules.noise_duration < rules.noise_interval {
                            self.noise_active = false;
                            self.noise_rate = 0.0;
                            self.next_noise_change += rules.noise_interval - rules.noise_duration;
                        } else {
                            self.start_noise_burst(rules);
                            self.next_noise_change += rules.noise_duration;
                        }
                    }
                }
                Timers::PerRobot => self.own_timers(rules, t),
            }
        }
        out
    }

    /// The firmware's per-robot timers at time `t` (a segment boundary).
    fn own_timers(&mut self, rules: &GroundRobotRules, t: f64) {
        if t >= self.next_noise_change {
            if self.noise_active && rules.noise_duration < rules.noise_interval {
                self.noise_active = false;
                self.noise_rate = 0.0;
                self.next_noise_change = self.next_noise_start;
            } else {
                self.start_noise_burst(rules);
                self.next_noise_change = t + rules.noise_duration;
                self.next_noise_start = t + rules.noise_interval;
            }
        }
        if !self.reversal_due && t >= self.next_reversal {
            self.reversal_due = true;
        }
        if self.reversal_due && !self.noise_active && !self.top_touching() {
            self.reversal_due = false;
            self.timer_reversal(rules);
            self.next_reversal = t + rules.reversal_interval;
        }
    }

    /// Applies the arena edges after a move: crossing y <= 0 scores; another edge stalls the
    /// robot there, holds it there in play, or removes it, by the rule set. Returns the new
    /// status if it changed (a held robot stays `Active`).
    pub fn check_exit(&mut self, size: f64, exit_rule: ExitRule) -> Option<RobotStatus> {
        self.check_exit_past(size, 0.0, exit_rule)
    }

    /// As `check_exit`, with robots leaving (scoring or lost) only `margin` past a line.
    pub fn check_exit_past(&mut self, size: f64, margin: f64, exit_rule: ExitRule) -> Option<RobotStatus> {
        if self.status != RobotStatus::Active {
            return None;
        }
        let p = self.pos;
        let leaves = exit_rule == ExitRule::RemoveAsLost;
        let past = |v: f64| if leaves { v <= -margin || v >= size + margin } else { v <= 0.0 || v >= size };
        let status = if p.y <= -margin {
            RobotStatus::Herded
        } else if past(p.x) || (if leaves { p.y >= size + margin } else { p.y >= size }) {
            match exit_rule {
                ExitRule::StallAtEdge => RobotStatus::Stalled,
                ExitRule::RemoveAsLost => RobotStatus::Lost,
                ExitRule::HoldAtEdge => {
                    // Pushing against the edge: what lies past it is taken back, the motion
                    // along it stays; heading, timer and pending turns are untouched.
                    self.pos = Vector2::new(p.x.clamp(0.0, size), p.y.min(size));
                    return None;
                }
            }
        } else {
            return None;
        };
        self.pos = Vector2::new(p.x.clamp(0.0, size), p.y.clamp(0.0, size));
        self.status = status;
        self.turns.clear();
        Some(status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, Stream};
    use crate::rules::Rules;

    fn quiet(mut r: GroundRobotRules) -> GroundRobotRules {
        r.noise_max_heading_change = 0.0;
        r.reversal_at_start = false;
        r
    }

    #[test]
    fn timer_at_start_reverses_at_t0() {
        let mut rules = quiet(Rules::paper().robots);
        rules.reversal_at_start = true;
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 0.0, &rules, stream(1, Stream::GroundRobot, 0));
        assert!((r.turns.t_turn() - rules.reversal_duration).abs() < 1e-12, "eq. 1 fires at t = 0");
        r.advance(&rules, 0.0, 10.0);
        assert!(r.pos.x < 10.0 && (wrap_pi(r.heading() - PI)).abs() < 1e-9);
        // Mid-game states are the same either way.
        let a = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 41.0, &rules, stream(1, Stream::GroundRobot, 0));
        let b = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 41.0, &quiet(rules.clone()), stream(1, Stream::GroundRobot, 0));
        assert_eq!(a.turns, b.turns);
    }

    #[test]
    fn top_touch_directions() {
        let mut rules = quiet(Rules::paper().robots);
        for (turn, dir) in [(TopTouchTurn::WithReversal, 1.0), (TopTouchTurn::Clockwise, -1.0)] {
            rules.top_touch_turn = turn;
            for reversal in [1.0, -1.0] {
                rules.reversal_direction = reversal;
                let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rules, stream(1, Stream::GroundRobot, 0));
                r.top_touch(&rules);
                let want = if turn == TopTouchTurn::WithReversal { reversal } else { dir };
                assert_eq!(r.turns.front().unwrap().direction, want, "{turn:?} reversal {reversal}");
            }
        }
        rules.top_touch_turn = TopTouchTurn::RandomSide;
        let sides: Vec<f64> = (0..64)
            .map(|i| {
                let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rules, stream(i, Stream::GroundRobot, 0));
                r.top_touch(&rules);
                r.turns.front().unwrap().direction
            })
            .collect();
        assert!(sides.contains(&1.0) && sides.contains(&-1.0), "random side takes both");
    }

    #[test]
    fn held_at_the_edge_stays_in_play_and_turns_back() {
        let rules = quiet(Rules::paper().robots);
        // Heading west towards x = 0, 1 s from it; the timer reverses it at t = 20.
        let mut r = GroundRobot::natural(0, Vector2::new(0.33, 10.0), PI, 1.0, &rules, stream(1, Stream::GroundRobot, 0));
        let mut t = 1.0;
        while t < 19.0 {
            r.advance(&rules, t, t + 0.02);
            assert_eq!(r.check_exit(20.0, ExitRule::HoldAtEdge), None);
            t += 0.02;
        }
        assert_eq!(r.status, RobotStatus::Active);
        assert!(r.pos.x >= 0.0 && r.pos.x < 1e-9, "held on the edge: {}", r.pos.x);
        assert!((r.pos.y - 10.0).abs() < 1e-9, "no motion along the edge when facing it");
        while t < 30.0 {
            r.advance(&rules, t, t + 0.02);
            r.check_exit(20.0, ExitRule::HoldAtEdge);
            t += 0.02;
        }
        assert!(r.pos.x > 2.0, "after the reversal it drives back in: {}", r.pos.x);
        // An action turns a held robot too.
        let mut s = GroundRobot::natural(1, Vector2::new(0.0, 10.0), PI, 5.0, &rules, stream(1, Stream::GroundRobot, 1));
        assert!(s.head_touch(&rules));
    }

    #[test]
    fn straight_motion_at_v0() {
        let rules = quiet(Rules::paper().robots);
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 0.0, &rules, stream(1, Stream::GroundRobot, 0));
        let i = r.advance(&rules, 0.0, 10.0);
        assert!((r.pos.x - (10.0 + 3.3)).abs() < 1e-9);
        assert!((i.position.x - (100.0 + 0.5 * 0.33 * 100.0)).abs() < 1e-9);
    }

    #[test]
    fn arc_matches_fine_euler() {
        let rules = Rules::paper().robots;
        for phi in [0.001, 0.2, 0.49, 0.51, 1.5, -0.3] {
            let mut r = GroundRobot::natural(0, Vector2::new(0.0, 0.0), 0.3, 0.0, &quiet(rules.clone()), stream(1, Stream::GroundRobot, 0));
            r.noise_rate = phi; // over 1 s
            let tau = 1.0;
            let (e, f, g) = arc_factors(phi * tau);
            let v = rules.speed;
            let p = r.pos + rotate(r.dir, f) * (v * tau);
            let ip = r.pos * tau + rotate(r.dir, g) * (v * tau * tau);
            let d = rotate(r.dir, e);
            // reference by fine integration
            let n = 200_000;
            let h = tau / n as f64;
            let (mut x, mut y, mut th) = (0.0f64, 0.0f64, 0.3f64);
            let (mut ix, mut iy) = (0.0, 0.0);
            for _ in 0..n {
                let (xm, ym) = (x + 0.5 * h * v * (th + 0.5 * h * phi).cos(), y + 0.5 * h * v * (th + 0.5 * h * phi).sin());
                ix += xm * h;
                iy += ym * h;
                x += h * v * (th + 0.5 * h * phi).cos();
                y += h * v * (th + 0.5 * h * phi).sin();
                th += h * phi;
            }
            assert!((p.x - x).abs() < 1e-8 && (p.y - y).abs() < 1e-8, "phi {phi}");
            assert!((ip.x - ix).abs() < 1e-8 && (ip.y - iy).abs() < 1e-8, "phi {phi}");
            assert!((d.x - th.cos()).abs() < 1e-9 && (d.y - th.sin()).abs() < 1e-9);
        }
    }

    #[test]
    fn timer_reverses_every_delta_in_place() {
        let rules = quiet(Rules::paper().robots);
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 0.0, &rules, stream(1, Stream::GroundRobot, 0));
        r.advance(&rules, 0.0, 19.999);
        assert!(!r.is_turning());
        r.advance(&rules, 19.999, 20.0);
        assert!(r.is_turning(), "timer fires at t = Delta (eq. 1)");
        assert!((r.turns.t_turn() - rules.reversal_duration).abs() < 1e-9);
        let before = r.pos;
        r.advance(&rules, 20.0, 20.0 + rules.reversal_duration);
        assert!((r.pos - before).norm() < 1e-12, "stationary while turning (eq. 7)");
        assert!(!r.is_turning());
        assert!((wrap_pi(r.heading() - PI)).abs() < 1e-9);
        // and drives back
        r.advance(&rules, 20.0 + rules.reversal_duration, 30.0);
        assert!(r.pos.x < before.x);
    }

    #[test]
    fn head_touch_adds_pi_over_omega0_and_top_touch_a_quarter() {
        let rules = quiet(Rules::paper().robots);
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rules, stream(1, Stream::GroundRobot, 0));
        assert_eq!(r.turns.t_turn(), 0.0);
        r.head_touch(&rules);
        assert!((r.turns.t_turn() - PI / rules.turn_rate()).abs() < 1e-12);
        r.top_touch(&rules);
        assert!((r.turns.t_turn() - PI / rules.turn_rate() - PI / (4.0 * rules.turn_rate())).abs() < 1e-12);
    }

    #[test]
    fn iarc_bumper_ignored_while_reversing_and_top_touch_interrupts() {
        let rules = quiet(Rules::iarc().robots);
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 20.5, &rules, stream(1, Stream::GroundRobot, 0));
        assert!(r.is_turning());
        assert!(!r.head_touch(&rules));
        assert!(r.top_touch(&rules));
        assert!((r.turns.t_turn() - rules.top_touch_duration()).abs() < 1e-12);
        assert_eq!(r.turns.front().unwrap().direction, -1.0, "clockwise");
    }

    #[test]
    fn exits() {
        let rules = Rules::iarc();
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 0.1), -PI / 2.0, 1.0, &rules.robots, stream(1, Stream::GroundRobot, 0));
        r.advance(&rules.robots, 1.0, 2.0);
        assert_eq!(r.check_exit(20.0, rules.robots.exit_rule), Some(RobotStatus::Herded));
        assert_eq!(r.pos.y, 0.0);
        let mut s = GroundRobot::natural(1, Vector2::new(0.1, 10.0), PI, 1.0, &rules.robots, stream(1, Stream::GroundRobot, 1));
        s.advance(&rules.robots, 1.0, 2.0);
        assert_eq!(s.check_exit(20.0, ExitRule::StallAtEdge), Some(RobotStatus::Stalled));
        let p = s.pos;
        s.advance(&rules.robots, 2.0, 10.0);
        assert_eq!(s.pos, p, "a stalled robot stays put");
    }

    #[test]
    fn wraps() {
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-0.5) + 0.5).abs() < 1e-12);
        assert!(wrap_2pi(-1e-18) < TAU);
    }

    fn firmware() -> GroundRobotRules {
        let mut r = Rules::iarc().robots;
        r.noise_max_heading_change = 0.0;
        r
    }

    #[test]
    fn firmware_reversal_waits_out_a_noise_burst_on_the_robots_own_clock() {
        // Bursts of 0.85 s start at 0, 5, 10, 15, 20 s on the robot's clock; the 20 s
        // reversal falls into the burst at 20 s and waits for its end (firmware v2.2).
        let rules = firmware();
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 0.0, &rules, stream(1, Stream::GroundRobot, 0));
        r.advance(&rules, 0.0, 20.5);
        assert!(!r.is_turning() && r.noise_active(), "still in the burst at 20.5 s, reversal waiting");
        r.advance(&rules, 20.5, 20.9);
        assert!(r.is_turning(), "the reversal starts when the burst ends (20.85 s)");
        // The next one is 20 s after this one, not at 40 s.
        r.advance(&rules, 20.9, 40.5);
        assert!(!r.is_turning(), "no reversal at 40 s");
        r.advance(&rules, 40.5, 40.9);
        assert!(r.is_turning(), "reversal at 40.85 s");
        // With the global schedule (the paper's eq. 1) it comes at 20 s exactly.
        let global = GroundRobotRules { timers: Timers::Global, ..firmware() };
        let mut g = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 0.0, &global, stream(1, Stream::GroundRobot, 0));
        g.advance(&global, 0.0, 20.01);
        assert!(g.is_turning());
    }

    #[test]
    fn firmware_top_touch_cancels_a_burst_and_the_reversal_waits_for_it() {
        let rules = firmware();
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 0.0, &rules, stream(1, Stream::GroundRobot, 0));
        r.advance(&rules, 0.0, 19.9);
        assert!(!r.noise_active());
        r.advance(&rules, 19.9, 19.95);
        assert!(r.top_touch(&rules));
        // The burst due at 20 s starts during the top touch (a burst turns nothing while
        // turning in place), the reversal waits for both.
        r.advance(&rules, 19.95, 20.1);
        assert!(r.top_touching() && r.noise_active());
        assert!(r.top_touch(&rules), "a new top touch replaces the one in progress");
        assert!(!r.noise_active(), "and cancels the burst");
        r.advance(&rules, 20.1, 20.1 + rules.top_touch_duration() + 0.01);
        assert!(r.is_turning() && !r.top_touching(), "the waiting reversal follows the top touch at once");
    }

    #[test]
    fn firmware_bumper_reverses_during_a_top_touch_but_not_during_a_reversal() {
        let rules = firmware();
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rules, stream(1, Stream::GroundRobot, 0));
        assert!(r.top_touch(&rules));
        assert!(r.head_touch(&rules), "bumper during a top touch");
        assert!(!r.top_touching() && (r.turns.t_turn() - rules.reversal_duration).abs() < 1e-12, "the top touch is replaced by a reversal");
        assert!(!r.head_touch(&rules), "bumper during a reversal is ignored");
        assert!((rules.reversal_duration - 2.15).abs() < 1e-12 && (rules.top_touch_duration() - 2.15 / 4.0).abs() < 1e-12, "reverseLength 2150 ms, topTouchTime a quarter");
    }

    #[test]
    fn robots_leave_only_past_the_margin() {
        let rules = firmware();
        let mut r = GroundRobot::natural(0, Vector2::new(10.0, -0.3), 0.0, 3.0, &rules, stream(1, Stream::GroundRobot, 0));
        assert_eq!(r.check_exit_past(20.0, 0.5, ExitRule::RemoveAsLost), None, "0.3 m past the green line: still in play");
        r.pos.y = -0.6;
        assert_eq!(r.check_exit_past(20.0, 0.5, ExitRule::RemoveAsLost), Some(RobotStatus::Herded));
        let mut s = GroundRobot::natural(1, Vector2::new(20.4, 5.0), 0.0, 3.0, &rules, stream(1, Stream::GroundRobot, 1));
        assert_eq!(s.check_exit_past(20.0, 0.5, ExitRule::RemoveAsLost), None);
        s.pos.x = 20.51;
        assert_eq!(s.check_exit_past(20.0, 0.5, ExitRule::RemoveAsLost), Some(RobotStatus::Lost));
    }
}
