//! Decision policies: the paper's greedy LUT policy (eqs. 18, 22) and a position-aware
//! Monte-Carlo rollout policy that goes beyond it.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};
use std::fmt;
use std::str::FromStr;

use game_model::interfaces::{horizontal, ArenaEstimate, Decision, RobotEstimate};
use game_model::rng::{stream, Stream};
use game_model::{apply_action, obstacle, Action, ActionDelayPredictor, GroundRobot, RobotStatus, Rules};

use crate::lut::Lut;

/// A decision maker: arena estimate in, decision out.
pub trait Policy: Send {
    fn name(&self) -> PolicyName;
    fn decide(&mut self, arena: &ArenaEstimate) -> Decision;
    /// Weigh each target's value by the chance of finding it within `radius` m of its
    /// track after the action's delay (`crate::search::found_probability`); `None` (the
    /// default, and the oracle's sensing) takes the estimates as exact.
    fn set_belief(&mut self, _radius: Option<f64>) {}
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyName {
    /// The paper's greedy policy over the LUT.
    PaperLut,
    /// Position-aware rollout of the game model, choosing the best gain per second.
    Rollout,
    /// Never acts: the game without a drone (baseline).
    Idle,
    /// The paper's deep Q-network (Algorithm 1), from a weights file.
    Dqn,
}

impl PolicyName {
    pub const ALL: [PolicyName; 4] = [PolicyName::PaperLut, PolicyName::Rollout, PolicyName::Idle, PolicyName::Dqn];
    pub fn as_str(self) -> &'static str {
        match self {
            PolicyName::PaperLut => "paper-lut",
            PolicyName::Rollout => "rollout",
            PolicyName::Idle => "idle",
            PolicyName::Dqn => "dqn",
        }
    }
}

impl fmt::Display for PolicyName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for PolicyName {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        PolicyName::ALL.into_iter().find(|p| p.as_str() == s).ok_or_else(|| {
            let known: Vec<String> = PolicyName::ALL.iter().map(|p| format!("'{p}'")).collect();
            format!("unknown policy '{s}' (expected one of {})", known.join(", "))
        })
    }
}

fn candidates(arena: &ArenaEstimate) -> impl Iterator<Item = (&RobotEstimate, f64)> {
    let drone = horizontal(&arena.drone.pos);
    arena.robots.iter().filter(|r| r.status == RobotStatus::Active).map(move |r| (r, (r.pos - drone).norm()))
}

/// Which heading the table is read at for a robot that is still turning in place (after
/// the timer's reversal or an earlier action). Decisions come when the previous action
/// ends, so the last target is often still turning when the next decision is made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TurningRobot {
    /// Its heading right now, mid-rotation (eq. 18 read literally: s_i(t)).
    Current,
    /// The heading it will have once its pending rotation is done.
    AfterTurn,
    /// Not a candidate until its rotation is done.
    Excluded,
    /// As the table's own samples are: a robot in its natural state (Alg. 2 samples the
    /// heading of a robot whose timer reversal, early in a period, is still to come), so
    /// the heading after its pending action turns, with the timer's reversal left for the
    /// table. `after-turn` counts that reversal twice. The default: the table is a
    /// function of natural states, and a state is looked up as the one it stands for.
    #[default]
    Natural,
}

impl TurningRobot {
    pub const ALL: [TurningRobot; 4] = [TurningRobot::Current, TurningRobot::AfterTurn, TurningRobot::Excluded, TurningRobot::Natural];
    pub fn as_str(self) -> &'static str {
        match self {
            TurningRobot::Current => "current",
            TurningRobot::AfterTurn => "after-turn",
            TurningRobot::Excluded => "excluded",
            TurningRobot::Natural => "natural",
        }
    }
}

/// The rotation a robot in its natural state, `time_in_period` into its period at game
/// time `t`, still has to do: the rest of the timer's reversal early in a period (signed,
/// rad; 0 otherwise).
pub fn natural_turn_remaining(rules: &game_model::rules::GroundRobotRules, t: f64, time_in_period: f64) -> f64 {
    rules.reversal_left(t, time_in_period) * rules.turn_rate() * rules.reversal_direction
}

impl fmt::Display for TurningRobot {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for TurningRobot {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        TurningRobot::ALL.into_iter().find(|p| p.as_str() == s).ok_or_else(|| format!("unknown turning-robot reading '{s}' (expected 'current', 'after-turn', 'excluded' or 'natural')"))
    }
}

/// The paper's policy: a = argmax_a r-hat(d_{g,i}, theta_i, t, a_{i,j}) over every robot
/// still in the arena and every operation (eqs. 18, 22). Position-blind by design.
pub struct PaperLutPolicy {
    lut: Lut,
    turning: TurningRobot,
    /// The rules (the `natural` reading needs the timer's, the delay the obstacle robots').
    rules: Option<Rules>,
    /// Found radius of [`Policy::set_belief`].
    belief: Option<f64>,
}

impl PaperLutPolicy {
    pub fn new(lut: Lut) -> PaperLutPolicy {
        PaperLutPolicy { lut, turning: TurningRobot::Current, rules: None, belief: None }
    }
    /// The policy reading a turning robot's state as `turning` says, for `rules`.
    pub fn with_turning(lut: Lut, turning: TurningRobot, rules: &Rules) -> PaperLutPolicy {
        PaperLutPolicy { lut, turning, rules: Some(rules.clone()), belief: None }
    }
    pub fn lut(&self) -> &Lut {
        &self.lut
    }
}

impl Policy for PaperLutPolicy {
    fn name(&self) -> PolicyName {
        PolicyName::PaperLut
    }

    fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
        let mut best = Decision::wait(arena.t);
        let mut best_value = f64::NEG_INFINITY;
        for (r, d) in candidates(arena) {
            let heading = match self.turning {
                TurningRobot::Excluded if r.turning => continue,
                TurningRobot::AfterTurn => game_model::wrap_2pi(r.heading + r.turn_remaining),
                TurningRobot::Natural if r.turning => {
                    let natural = self.rules.as_ref().map_or(0.0, |rules| natural_turn_remaining(&rules.robots, arena.t, r.time_in_period));
                    // The timer's reversal is part of what is pending when there is that much
                    // left the same way; the rest came from actions.
                    let action_part = if natural != 0.0 && r.turn_remaining * natural > 0.0 && r.turn_remaining.abs() >= natural.abs() - 1e-6 { r.turn_remaining - natural } else { r.turn_remaining };
                    game_model::wrap_2pi(r.heading + action_part)
                }
                _ => r.heading,
            };
            let nothing = self.lut.value(d, heading, r.time_in_period, Action::None);
            for action in Action::ALL {
                let mut v = self.lut.value(d, heading, r.time_in_period, action);
                let predicted_delay = match &self.rules {
                    Some(rules) => self.lut.predictor().predict_in(rules, arena, r, action),
                    None => self.lut.predictor().predict(d, action),
                };
                if let (Some(radius), Some(rules), true) = (self.belief, &self.rules, action != Action::None) {
                    // Not found, the action does nothing.
                    let p = crate::search::found_probability(rules, r, predicted_delay, radius);
                    v = p * v + (1.0 - p) * nothing;
                }
                if v > best_value {
                    best_value = v;
                    best = Decision { t: arena.t, target: (action != Action::None).then_some(r.id), action, predicted_delay, expected_reward: v, search: None };
                }
            }
        }
        if best.target.is_none() {
            return Decision { expected_reward: best_value.max(0.0), ..Decision::wait(arena.t) };
        }
        best
    }

    fn set_belief(&mut self, radius: Option<f64>) {
        self.belief = radius;
    }
}

/// The baseline: the drone never acts.
pub struct IdlePolicy;

impl Policy for IdlePolicy {
    fn name(&self) -> PolicyName {
        PolicyName::Idle
    }
    fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
        Decision::wait(arena.t)
    }
}

/// Parameters of the rollout policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RolloutParams {
    /// Monte-Carlo samples per candidate robot.
    pub samples: usize,
    /// Length of the averaging window after the action, in reversal periods (eq. 10 uses 2).
    pub window_periods: f64,
    /// y charged for a robot that leaves by another edge or stalls there, m.
    pub exit_penalty_y: f64,
    /// Fixed cost added to the predicted delay when ranking by gain per second, s.
    pub overhead_s: f64,
    /// Gains below this are not worth flying for, m.
    pub min_gain: f64,
    /// No action whose contact point is this close to a predicted obstacle robot, m.
    pub obstacle_margin: f64,
    /// Worth of heading along the north-south axis, m per unit of |sin theta|: a robot
    /// on a north-south line can be driven by head touches, one along the edge cannot.
    pub alignment_weight: f64,
}

impl Default for RolloutParams {
    fn default() -> Self {
        RolloutParams { samples: 16, window_periods: 2.0, exit_penalty_y: 30.0, overhead_s: 1.0, min_gain: 0.05, obstacle_margin: 1.2, alignment_weight: 4.0 }
    }
}

/// Our policy. For each robot and operation it rolls the game model forward from the
/// robot's estimated state, with the arena's edges (the green edge scores and holds the
/// robot at y = 0, other edges cost `exit_penalty_y`), applies the operation after the
/// predicted action delay, and measures the mean y over the following window against
/// doing nothing, with common random numbers. It ranks candidates by that gain per
/// second of flight and skips contact points that a predicted obstacle robot would be near.
pub struct RolloutPolicy {
    rules: Rules,
    predictor: ActionDelayPredictor,
    params: RolloutParams,
    seed: u64,
    decisions: u64,
    /// Found radius of [`Policy::set_belief`].
    belief: Option<f64>,
}

impl RolloutPolicy {
    pub fn new(rules: Rules, predictor: ActionDelayPredictor, params: RolloutParams, seed: u64) -> RolloutPolicy {
        RolloutPolicy { rules, predictor, params, seed, decisions: 0, belief: None }
    }

    /// Advances `robot` from `t0` to `t1` with the arena edges applied; returns the time
    /// integral of its effective y (0 once herded, the penalty once lost or stalled).
    fn advance_with_edges(&self, robot: &mut GroundRobot, t0: f64, t1: f64) -> f64 {
        let rr = &self.rules.robots;
        let size = self.rules.arena.size;
        let mut t = t0;
        let mut integral = 0.0;
        while t < t1 {
            match robot.status {
                RobotStatus::Active => {}
                RobotStatus::Herded => return integral,
                _ => return integral + self.params.exit_penalty_y * (t1 - t),
            }
            // No edge can be reached before this.
            let p = robot.pos;
            let margin = p.x.min(size - p.x).min(p.y).min(size - p.y);
            let step = (margin / rr.speed).max(0.25).min(t1 - t);
            integral += robot.advance(rr, t, t + step).position.y;
            t += step;
            robot.check_exit_past(size, self.rules.arena.removal_margin, rr.exit_rule);
        }
        integral
    }

    /// The y a robot's final state is worth: 0 once herded, the penalty once lost or stalled.
    fn final_y(&self, robot: &GroundRobot) -> f64 {
        match robot.status {
            RobotStatus::Active => robot.pos.y,
            RobotStatus::Herded => 0.0,
            _ => self.params.exit_penalty_y,
        }
    }

    /// |sin theta| for a robot still driving; a robot that has left counts as aligned (its
    /// worth is in its y).
    fn alignment(&self, robot: &GroundRobot) -> f64 {
        if robot.status == RobotStatus::Active {
            robot.direction().y.abs()
        } else {
            1.0
        }
    }

    fn obstacle_near(&self, arena: &ArenaEstimate, at: Vector2<f64>, dt: f64) -> bool {
        arena.obstacles.iter().any(|o| (obstacle::predict_position(&self.rules.obstacles, &self.rules.arena, o.pos, dt) - at).norm() < self.params.obstacle_margin)
    }

    /// Mean gains in effective y of (head, top) over doing nothing, for one robot.
    fn gains(&self, arena: &ArenaEstimate, r: &RobotEstimate) -> [Option<(f64, f64)>; 2] {
        let rr = &self.rules.robots;
        let window = self.params.window_periods * rr.reversal_interval;
        let t = arena.t;
        let mut out = [None, None];
        for (slot, action) in [Action::Head, Action::Top].into_iter().enumerate() {
            let delay = self.predictor.predict_in(&self.rules, arena, r, action);
            let t_a = t + delay;
            // Where the contact will be (noise-free prediction).
            let mut m = r.to_model(&self.rules, t);
            self.advance_with_edges(&mut m, t, t_a);
            if m.status != RobotStatus::Active {
                continue;
            }
            let contact = if action == Action::Head { m.pos + m.direction() * self.rules.head_touch_radius() } else { m.pos };
            if self.obstacle_near(arena, contact, delay) {
                continue;
            }
            // The score is read at the end of the game: past it, only the final y counts.
            let end = self.rules.arena.duration;
            let mut sum = 0.0;
            for k in 0..self.params.samples {
                let rng = stream(self.seed ^ self.decisions.rotate_left(20), Stream::Rollout, (u64::from(r.id) << 16) | k as u64);
                let mut base = r.to_model_with_noise(&self.rules, t, rng);
                self.advance_with_edges(&mut base, t, t_a);
                let mut none = base.clone();
                let mut acted = base;
                apply_action(&mut acted, rr, action);
                let gain = if t_a + window <= end {
                    let j_none = self.advance_with_edges(&mut none, t_a, t_a + window);
                    let j_act = self.advance_with_edges(&mut acted, t_a, t_a + window);
                    (j_none - j_act) / window + self.params.alignment_weight * (self.alignment(&acted) - self.alignment(&none))
                } else {
                    self.advance_with_edges(&mut none, t_a, end);
                    self.advance_with_edges(&mut acted, t_a, end);
                    self.final_y(&none) - self.final_y(&acted)
                };
                sum += gain;
            }
            let found = self.belief.map_or(1.0, |radius| crate::search::found_probability(&self.rules, r, delay, radius));
            out[slot] = Some((found * sum / self.params.samples as f64, delay));
        }
        out
    }
}

impl Policy for RolloutPolicy {
    fn name(&self) -> PolicyName {
        PolicyName::Rollout
    }

    fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
        self.decisions += 1;
        let mut best = Decision::wait(arena.t);
        let mut best_rate = 0.0;
        for (r, _) in candidates(arena) {
            for (action, g) in [Action::Head, Action::Top].into_iter().zip(self.gains(arena, r)) {
                let Some((gain, delay)) = g else { continue };
                if gain < self.params.min_gain {
                    continue;
                }
                let rate = gain / (delay + self.params.overhead_s);
                if rate > best_rate {
                    best_rate = rate;
                    best = Decision::act(arena.t, r.id, action, delay, gain);
                }
            }
        }
        best
    }

    fn set_belief(&mut self, radius: Option<f64>) {
        self.belief = radius;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::interfaces::{DroneState, ObstacleEstimate};
    use nalgebra::Vector3;

    fn predictor() -> ActionDelayPredictor {
        ActionDelayPredictor { cruise_intercept_s: 1.0, cruise_s_per_m: 0.35, track_s: 0.8, approach_head_s: 2.2, approach_top_s: 1.4, detour_clearance_m: 0.0, detour_s_per_m: 0.0 }
    }

    /// The arena at game time `t` with one robot at (x, y) heading `heading`.
    fn arena(rules: &Rules, t: f64, x: f64, y: f64, heading: f64, obstacles: Vec<ObstacleEstimate>) -> ArenaEstimate {
        let robot = RobotEstimate { id: 0, pos: Vector2::new(x, y), heading, turning: false, turn_remaining: 0.0, time_in_period: rules.time_in_period(t), time_in_period_sigma: 0.0, status: RobotStatus::Active, last_seen: t, position_covariance: [0.0; 3], heading_sigma: 0.0 };
        ArenaEstimate { t, robots: vec![robot], obstacles, drone: DroneState { t, pos: Vector3::new(x, y + 3.0, 1.6), vel: Vector3::zeros(), yaw: 0.0 } }
    }

    fn policy(rules: &Rules, params: RolloutParams) -> RolloutPolicy {
        RolloutPolicy::new(rules.clone(), predictor(), params, 1)
    }

    #[test]
    fn turns_a_robot_heading_away_from_the_green_edge() {
        let rules = Rules::paper();
        // Heading north (away from y = 0), early in its period: a head touch sends it south.
        let d = policy(&rules, RolloutParams::default()).decide(&arena(&rules, 22.0, 10.0, 6.0, std::f64::consts::FRAC_PI_2, vec![]));
        assert_eq!(d.target, Some(0), "{d:?}");
        assert_eq!(d.action, Action::Head, "{d:?}");
        assert!(d.expected_reward > 1.0, "{d:?}");
        assert!((d.predicted_delay - predictor().predict(3.0, Action::Head)).abs() < 1e-9, "{d:?}");
    }

    #[test]
    fn leaves_a_robot_that_crosses_the_green_edge_on_its_own() {
        let rules = Rules::paper();
        // Heading south, 1.5 m from the edge, 18 s before its next reversal.
        let d = policy(&rules, RolloutParams::default()).decide(&arena(&rules, 22.0, 10.0, 1.5, -std::f64::consts::FRAC_PI_2, vec![]));
        assert_eq!(d.target, None, "{d:?}");
    }

    #[test]
    fn no_contact_point_near_a_predicted_obstacle_robot() {
        let rules = Rules::iarc();
        let obstacle = ObstacleEstimate { id: 0, pos: Vector2::new(15.0, 10.0), vel: Vector2::zeros() };
        let case = |margin: f64| {
            let params = RolloutParams { obstacle_margin: margin, ..RolloutParams::default() };
            policy(&rules, params).decide(&arena(&rules, 22.0, 10.0, 6.0, std::f64::consts::FRAC_PI_2, vec![obstacle]))
        };
        assert_eq!(case(0.0).target, Some(0), "with no margin the robot is worth acting on");
        // A margin wider than the arena puts every contact point near the obstacle robot.
        assert_eq!(case(40.0).target, None, "{:?}", case(40.0));
    }

    #[test]
    fn a_turning_robot_is_read_as_the_option_says() {
        // A table that rewards a head touch only on a robot heading east (bin 0) and a top
        // touch only on one heading north (bin 2); everything else is worth nothing.
        let rules = Rules::paper();
        let mut lut = crate::lut::Lut::build(&rules, &predictor(), 1, 1, &|_| {}).unwrap();
        lut.values.iter_mut().for_each(|v| *v = 0.0);
        let axes = lut.meta.axes.clone();
        for d in 0..20 {
            for t in 0..10 {
                let (dd, tt) = (d as f64 + 0.5, 2.0 * t as f64 + 1.0);
                lut.values[axes.state_index(dd, 0.0, tt) * 3 + Action::Head.index()] = 5.0;
                lut.values[axes.state_index(dd, std::f64::consts::FRAC_PI_2, tt) * 3 + Action::Top.index()] = 3.0;
            }
        }
        // The robot heads east now, and is turning a quarter turn counter-clockwise.
        let mut a = arena(&rules, 25.0, 10.0, 6.0, 0.0, vec![]);
        a.robots[0].turning = true;
        a.robots[0].turn_remaining = std::f64::consts::FRAC_PI_2;
        let decide = |turning, a: &ArenaEstimate| PaperLutPolicy::with_turning(lut.clone(), turning, &rules).decide(a);
        let now = decide(TurningRobot::Current, &a);
        assert_eq!((now.target, now.action), (Some(0), Action::Head), "{now:?}");
        let after = decide(TurningRobot::AfterTurn, &a);
        assert_eq!((after.target, after.action), (Some(0), Action::Top), "read at its heading after the turn: {after:?}");
        let excluded = decide(TurningRobot::Excluded, &a);
        assert_eq!(excluded.target, None, "no other candidate: {excluded:?}");
        // Natural: at t = 25 s no timer reversal is pending, so it reads as after-turn.
        assert_eq!(decide(TurningRobot::Natural, &a).action, Action::Top);
        // At t = 21 s (1 s into a period) a pending quarter turn that is the rest of the
        // timer's reversal is left for the table: read at its current heading.
        let mut b = arena(&rules, 20.0 + rules.robots.reversal_duration - 0.5 * rules.robots.reversal_duration / 2.0, 10.0, 6.0, 0.0, vec![]);
        b.robots[0].turning = true;
        b.robots[0].turn_remaining = natural_turn_remaining(&rules.robots, b.t, b.robots[0].time_in_period);
        assert!((b.robots[0].turn_remaining - std::f64::consts::FRAC_PI_4).abs() < 1e-9, "{}", b.robots[0].turn_remaining);
        assert_eq!(decide(TurningRobot::Natural, &b).action, Action::Head, "the timer's reversal is not counted twice");
        // ...plus a quarter turn from a top touch: that part is counted.
        b.robots[0].turn_remaining += std::f64::consts::FRAC_PI_2;
        assert_eq!(decide(TurningRobot::Natural, &b).action, Action::Top);
        // Once it has stopped turning every reading agrees.
        a.robots[0].turning = false;
        a.robots[0].turn_remaining = 0.0;
        for t in TurningRobot::ALL {
            assert_eq!(decide(t, &a).action, Action::Head, "{t}");
        }
    }
}
