//! Action-delay predictor (paper Sec. VI, eqs. 24-25): t_a(d) = t_cr(d) + t_tr + t_ap,
//! with a cruise time linear in the drone-target distance and constant track and approach
//! times, plus a detour term when the target is near an obstacle robot's predicted
//! position while the drone works at it. Its parameters are fitted by running the planner and the drone model
//! (`shepherd delay fit`) so that the prediction is not shorter than the real delay.

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use crate::interfaces::{horizontal, Action, ArenaEstimate, ObstacleEstimate, RobotEstimate};
use crate::robot::GroundRobot;
use crate::rules::Rules;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionDelayPredictor {
    /// t_cr(d) = cruise_intercept_s + cruise_s_per_m * d.
    pub cruise_intercept_s: f64,
    pub cruise_s_per_m: f64,
    /// t_tr: track phase, about constant (Table II).
    pub track_s: f64,
    /// t_ap for a head block (landing in front).
    pub approach_head_s: f64,
    /// t_ap for a top touch.
    pub approach_top_s: f64,
    /// The detour: a flight whose target comes closer than this to an obstacle robot's
    /// predicted position while the drone works at it (`path_clearance`) takes longer, m
    /// (0: no detour term).
    #[serde(default)]
    pub detour_clearance_m: f64,
    /// ...by this much per metre of clearance it lacks, s/m.
    #[serde(default)]
    pub detour_s_per_m: f64,
}

/// Step of the flight's timeline on which clearance is measured, s.
const CLEARANCE_STEP_S: f64 = 0.1;

impl ActionDelayPredictor {
    /// Predicted delay t_a-hat(d) on a clear path, for an action on a target at horizontal
    /// distance `d` (eq. 25). `None` (wait) costs the cruise and track time of a flight to
    /// the target.
    pub fn predict(&self, d: f64, action: Action) -> f64 {
        let base = self.cruise_intercept_s + self.cruise_s_per_m * d.max(0.0) + self.track_s;
        base + self.approach(action)
    }

    fn approach(&self, action: Action) -> f64 {
        match action {
            Action::None => 0.0,
            Action::Head => self.approach_head_s,
            Action::Top => self.approach_top_s,
        }
    }

    /// Predicted delay of the flight from `drone` to the robot `target` (its noise-free
    /// model at game time `t`) among the `obstacles` (as estimated now): the clear-path
    /// delay plus the detour its clearance calls for (eq. 25 with the clearance as a
    /// feature).
    pub fn predict_flight(&self, rules: &Rules, drone: Vector2<f64>, target: &GroundRobot, t: f64, obstacles: &[ObstacleEstimate], action: Action) -> f64 {
        let base = self.predict((target.pos - drone).norm(), action);
        if self.detour_s_per_m == 0.0 || obstacles.is_empty() {
            return base;
        }
        base + self.detour_s(self.path_clearance(rules, drone, target, t, obstacles, action))
    }

    /// `predict_flight` from where the drone is in `arena` to its robot `robot`, among its
    /// obstacle robots: what a decider predicts for an action on that robot.
    pub fn predict_in(&self, rules: &Rules, arena: &ArenaEstimate, robot: &RobotEstimate, action: Action) -> f64 {
        let drone = horizontal(&arena.drone.pos);
        if self.detour_s_per_m == 0.0 || arena.obstacles.is_empty() {
            return self.predict((robot.pos - drone).norm(), action);
        }
        self.predict_flight(rules, drone, &robot.to_model(rules, arena.t), arena.t, &arena.obstacles, action)
    }

    /// The detour a path with `clearance` is predicted to take, s.
    pub fn detour_s(&self, clearance: f64) -> f64 {
        self.detour_s_per_m * (self.detour_clearance_m - clearance).max(0.0)
    }

    /// The least horizontal distance, m, between the target and an obstacle robot's predicted
    /// position while the drone works at it: from its arrival (`cruise_s_per_m` * d after the
    /// decision at `t`) through the track and the approach, the target driving on as its
    /// noise-free model does and each obstacle robot its circle from where it is now. Near
    /// an obstacle robot the planner's repulsion and safety layer keep the drone from closing
    /// on its reference, and the track drags on until the obstacle robot has passed (the
    /// fitted flights' long delays are long tracks); the cruise's own dodges cost little.
    /// Infinite with no obstacles. It leaves out `cruise_intercept_s` (and the detour), so
    /// that fitting them does not change the feature they are fitted on.
    pub fn path_clearance(&self, rules: &Rules, drone: Vector2<f64>, target: &GroundRobot, t: f64, obstacles: &[ObstacleEstimate], action: Action) -> f64 {
        let (or, ar, rr) = (&rules.obstacles, &rules.arena, &rules.robots);
        let arrival = self.cruise_s_per_m * (target.pos - drone).norm();
        let stay = self.track_s + self.approach(action);
        let steps = (stay / CLEARANCE_STEP_S).ceil().clamp(1.0, 1e4) as usize;
        let mut robot = target.clone();
        let mut now = t;
        let mut least = f64::INFINITY;
        for k in 0..=steps {
            let tau = arrival + stay * k as f64 / steps as f64;
            robot.advance(rr, now, t + tau);
            now = t + tau;
            for o in obstacles {
                least = least.min((crate::obstacle::predict_position(or, ar, o.pos, tau) - robot.pos).norm());
            }
        }
        least
    }

    /// Rejects parameters that are not finite, negative, or would predict a delay longer than
    /// the game (`rules`' duration) for some target in its arena.
    pub fn validate(&self, rules: &crate::Rules) -> Result<(), crate::ModelError> {
        let game = rules.arena.duration;
        let diagonal = rules.arena.size * std::f64::consts::SQRT_2;
        let fields = [
            ("cruise_intercept_s", self.cruise_intercept_s, self.cruise_intercept_s),
            ("cruise_s_per_m", self.cruise_s_per_m, self.cruise_s_per_m * diagonal),
            ("track_s", self.track_s, self.track_s),
            ("approach_head_s", self.approach_head_s, self.approach_head_s),
            ("approach_top_s", self.approach_top_s, self.approach_top_s),
            ("detour_clearance_m", self.detour_clearance_m, 0.0),
            ("detour_s_per_m", self.detour_s_per_m, self.detour_s(0.0)),
        ];
        for (name, v, seconds) in fields {
            let why = if !v.is_finite() || v < 0.0 {
                "must be a finite, non-negative number".to_string()
            } else if seconds > game {
                format!("predicts more than the game's {game} s")
            } else {
                continue;
            };
            return Err(crate::ModelError::BadParameter { name: format!("predictor.{name}"), value: v.to_string(), why });
        }
        let longest = self.predict(diagonal, Action::Top).max(self.predict(diagonal, Action::Head)) + self.detour_s(0.0);
        if longest > game {
            return Err(crate::ModelError::BadParameter { name: "predictor".into(), value: format!("{longest:.1} s across the arena"), why: format!("predicts more than the game's {game} s") });
        }
        Ok(())
    }

    pub fn fingerprint(&self) -> String {
        crate::rules::fingerprint_of(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, Stream};

    fn predictor() -> ActionDelayPredictor {
        ActionDelayPredictor { cruise_intercept_s: 0.8, cruise_s_per_m: 0.35, track_s: 0.8, approach_head_s: 2.2, approach_top_s: 1.4, detour_clearance_m: 2.5, detour_s_per_m: 2.0 }
    }

    /// A noise-free robot at `pos` heading `heading` at game time 3 s (mid-period: no
    /// reversal for the next 17 s).
    fn robot(rules: &Rules, pos: Vector2<f64>, heading: f64) -> GroundRobot {
        let mut r = rules.robots.clone();
        r.noise_max_heading_change = 0.0;
        GroundRobot::natural(0, pos, heading, 3.0, &r, stream(1, Stream::GroundRobot, 0)).noise_free()
    }

    #[test]
    fn a_clear_target_is_predicted_as_eq_25_and_a_blocked_one_longer() {
        let rules = Rules::iarc();
        let p = predictor();
        // A target at (8, 10) driving south-east... parked: heading into it is irrelevant
        // for the clear case. 6 m: 0.8 + 0.35 * 6 + 0.8 + 1.4 = 5.1 s.
        let drone = Vector2::new(2.0, 10.0);
        let target = robot(&rules, Vector2::new(8.0, 10.0), 0.0);
        assert!((p.predict(6.0, Action::Top) - 5.1).abs() < 1e-12);
        assert_eq!(p.predict_flight(&rules, drone, &target, 3.0, &[], Action::Top), 5.1, "no obstacle, no detour");
        // An obstacle robot on the far side of its circle: the target drives east at 0.33
        // m/s towards it, but stays > 2.5 m away over the 2.1 + 2.2 s.
        let far = ObstacleEstimate { id: 0, pos: Vector2::new(10.0, 15.0), vel: Vector2::zeros() };
        assert!(p.path_clearance(&rules, drone, &target, 3.0, &[far], Action::Top) > 2.5);
        // A target at (6, 10) heading north, 5 m from the drone (arrival 1.75 s, then 2.2 s
        // there), and an obstacle robot on its circle 0.2 rad below (5, 10), driving
        // clockwise at 0.066 rad/s: at 3.0 s the obstacle robot is at (5, 10) and the
        // target at (6, 10.99), 1.41 m apart; at 3.6 s (5.01, 10.20) against (6, 11.19),
        // 1.40 m: the least, about 1.40 m.
        let (drone, target) = (Vector2::new(1.0, 10.0), robot(&rules, Vector2::new(6.0, 10.0), std::f64::consts::FRAC_PI_2));
        let close = ObstacleEstimate { id: 2, pos: Vector2::new(10.0 - 5.0 * 0.2f64.cos(), 10.0 - 5.0 * 0.2f64.sin()), vel: Vector2::zeros() };
        let c = p.path_clearance(&rules, drone, &target, 3.0, &[close], Action::Top);
        assert!((c - 1.40).abs() < 0.02, "clearance {c}");
        let blocked = p.predict_flight(&rules, drone, &target, 3.0, &[close], Action::Top);
        assert!((blocked - (p.predict(5.0, Action::Top) + 2.0 * (2.5 - c))).abs() < 1e-9, "{blocked}");
    }

    #[test]
    fn clearance_follows_the_obstacle_robot_along_its_circle() {
        // An obstacle robot on its 5 m circle at angle 0 (15, 10) drives clockwise at
        // 0.33 m/s; the drone works 12 s at a target on the circle, turning in place (a
        // reversal at t = 20 s), where the obstacle robot is 10 s later.
        let rules = Rules::iarc();
        let p = ActionDelayPredictor { cruise_intercept_s: 0.0, cruise_s_per_m: 0.0, track_s: 12.0, approach_head_s: 0.0, approach_top_s: 0.0, detour_clearance_m: 0.0, detour_s_per_m: 0.0 };
        let o = ObstacleEstimate { id: 0, pos: Vector2::new(15.0, 10.0), vel: Vector2::zeros() };
        let a: f64 = -0.33 * 10.0 / 5.0;
        let q = Vector2::new(10.0 + 5.0 * a.cos(), 10.0 + 5.0 * a.sin());
        let mut target = robot(&rules, q, 0.0);
        target.turns.push(30.0, 1.0);
        let c = p.path_clearance(&rules, q, &target, 3.0, &[o], Action::None);
        assert!(c < 0.05, "it passes through the target: {c}");
        assert!((q - o.pos).norm() > 3.0, "but is far away now");
    }

    #[test]
    fn bad_numbers_are_named() {
        let rules = Rules::iarc();
        let p = ActionDelayPredictor { detour_s_per_m: f64::NAN, ..predictor() };
        assert!(p.validate(&rules).unwrap_err().to_string().contains("predictor.detour_s_per_m"));
        let p = ActionDelayPredictor { detour_s_per_m: 1000.0, ..predictor() };
        assert!(p.validate(&rules).unwrap_err().to_string().contains("detour"));
        predictor().validate(&rules).unwrap();
    }
}
