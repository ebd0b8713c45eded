//! Periodic mean state (paper eqs. 10-12) and the instant reward (eqs. 16-17).

use nalgebra::Vector2;

use crate::interfaces::Action;
use crate::robot::{wrap_2pi, GroundRobot};
use crate::rules::GroundRobotRules;

/// The mean of a robot's state over two reversal periods, s-bar of eq. 10.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PeriodicMeanState {
    pub x: f64,
    pub y: f64,
    /// Circular mean of the heading, rad in [0, 2 pi).
    pub theta: f64,
}

impl PeriodicMeanState {
    pub fn position(&self) -> Vector2<f64> {
        Vector2::new(self.x, self.y)
    }
}

/// s-bar(t) of eq. 10: simulates a copy of `robot` (same noise stream) over
/// [t, t + 2T] with no action and averages its state. `robot` is left untouched.
pub fn periodic_mean_state(robot: &GroundRobot, rules: &GroundRobotRules, t: f64) -> PeriodicMeanState {
    let window = 2.0 * rules.reversal_interval;
    let mut copy = robot.clone();
    let i = copy.advance(rules, t, t + window);
    PeriodicMeanState {
        x: i.position.x / window,
        y: i.position.y / window,
        theta: wrap_2pi(i.direction.y.atan2(i.direction.x)),
    }
}

/// Applies operation `action` to `robot` (eq. 8); returns whether the robot took it.
pub fn apply_action(robot: &mut GroundRobot, rules: &GroundRobotRules, action: Action) -> bool {
    match action {
        Action::None => false,
        Action::Head => robot.head_touch(rules),
        Action::Top => robot.top_touch(rules),
    }
}

/// Instant rewards r^k = -sum_i delta y-bar_i^{k+1} (eqs. 16-17) of the three operations
/// (indexed as `Action::index`) applied to `robot` after their action delays `delays`
/// from the decision at global time `t_k`.
///
/// y-bar^k is the mean over [t_k, t_k + 2T] with no action (eq. 10); y-bar^{k+1} the mean
/// over [t_k + t_a, t_k + t_a + 2T] with the action applied at t_k + t_a (eq. 12). All runs
/// share the robot's noise stream (common random numbers), so the no-action reward is zero
/// up to the noise of eq. 11 and the three operations are compared on the same future.
/// Only the target's term of the sum is non-zero.
pub fn action_rewards(robot: &GroundRobot, rules: &GroundRobotRules, t_k: f64, delays: [f64; 3]) -> [f64; 3] {
    let window = 2.0 * rules.reversal_interval;
    let before = {
        let mut a = robot.clone();
        a.advance(rules, t_k, t_k + window).position.y / window
    };
    let mut out = [0.0; 3];
    for action in Action::ALL {
        let t_a = t_k + delays[action.index()].max(0.0);
        let mut b = robot.clone();
        b.advance(rules, t_k, t_a);
        apply_action(&mut b, rules, action);
        let after = b.advance(rules, t_a, t_a + window).position.y / window;
        out[action.index()] = -(after - before);
    }
    out
}

/// The instant reward of one operation alone, as `action_rewards` computes it for that
/// operation: for tables whose elements are sampled each on its own (Alg. 2).
pub fn action_reward(robot: &GroundRobot, rules: &GroundRobotRules, t_k: f64, action: Action, delay: f64) -> f64 {
    let window = 2.0 * rules.reversal_interval;
    let before = robot.clone().advance(rules, t_k, t_k + window).position.y / window;
    let t_a = t_k + delay.max(0.0);
    let mut b = robot.clone();
    b.advance(rules, t_k, t_a);
    apply_action(&mut b, rules, action);
    let after = b.advance(rules, t_a, t_a + window).position.y / window;
    -(after - before)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{stream, Stream};
    use crate::rules::Rules;
    use std::f64::consts::PI;

    #[test]
    fn no_action_mean_state_stays_put_eq11() {
        let mut rules = Rules::paper().robots;
        rules.noise_max_heading_change = 0.0;
        for (k, t0) in [0.0, 3.7, 11.0, 19.5].into_iter().enumerate() {
            let mut r = GroundRobot::natural(k, Vector2::new(10.0, 10.0), 1.1, 20.0 + t0, &rules, stream(3, Stream::GroundRobot, k as u64));
            let s0 = periodic_mean_state(&r, &rules, 20.0 + t0);
            for step in 1..8 {
                let (a, b) = (20.0 + t0 + (step - 1) as f64 * 3.1, 20.0 + t0 + step as f64 * 3.1);
                r.advance(&rules, a, b);
                let s = periodic_mean_state(&r, &rules, b);
                assert!((s.position() - s0.position()).norm() < 1e-9, "t0 {t0} step {step}: {:?} vs {:?}", s, s0);
            }
        }
    }

    #[test]
    fn head_touch_on_a_northbound_robot_pays() {
        // Heading north early in a period, a head touch sends it south for the rest of the
        // period: a positive reward; doing nothing earns zero (eq. 11).
        let mut rules = Rules::paper().robots;
        rules.noise_max_heading_change = 0.0;
        let r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), PI / 2.0, 25.0, &rules, stream(1, Stream::GroundRobot, 0));
        let [none, early, _] = action_rewards(&r, &rules, 25.0, [1.0; 3]);
        assert!(early > 1.0, "{early}");
        assert!(none.abs() < 1e-9);
    }
}
