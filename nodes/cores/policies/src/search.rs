//! Deciding under a camera's belief (issue 20, item 3): a target's value is weighed by the
//! chance that the drone finds it where its track says, once the action's delay has
//! passed, and the drone searches when what it knows is poor.
//!
//! **Found probability.** A track's position is Gaussian with the covariance the estimator
//! publishes; over a delay `d` its heading's uncertainty adds `(v d sigma_theta)^2` along
//! its path. The drone finds the robot when it is within `reacquire_radius_m` of where
//! the planner flies (the camera's footprint at the track altitude, about):
//! `p = 1 - exp(-R^2 / (2 sigma^2))` with `sigma^2` the mean of the two axes' variances.
//! An action not found does nothing, so its value is `p v(a) + (1 - p) v(nothing)`.
//!
//! **Search.** A coverage map of the arena (cells of `cell_m`) keeps when each cell was
//! last in view (a disc under the drone of radius `(z - robot height) view_slope`). The
//! robots not accounted for (the game's count less the herded, lost and confidently
//! tracked ones) are spread over the cells by their staleness `1 - exp(-age / tau)`
//! (a cell never seen has weight 1), and a poorly tracked robot adds its own mass around
//! its track. A search flight to a point at `altitude_m` finds the mass inside the view
//! there; its delay is the predictor's cruise to the point plus `dwell_s`. The search is
//! chosen over the inner policy's best action when the robots it expects to find, each
//! taken as worth the best action now and discounted by the extra flight time, are worth
//! more than that action: `found d_best / (d_best + d_search) > 1` (with nothing worth
//! doing, when `found >= min_found`).

use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

use game_model::interfaces::{ArenaEstimate, Decision, RobotEstimate};
use game_model::{Action, ActionDelayPredictor, RobotStatus, Rules};

use crate::{Policy, PolicyName};

/// The decider's settings for deciding on a camera's belief.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SearchParams {
    /// Radius around the flown-to point within which a target is found, m.
    pub reacquire_radius_m: f64,
    /// A track found with less probability than this (at no delay) counts as unaccounted.
    pub confident_found: f64,
    /// Coverage cell, m.
    pub cell_m: f64,
    /// View disc radius per metre of height above the robots' tops (tan of half the
    /// camera's narrower field of view; 61 deg: 0.59).
    pub view_slope: f64,
    /// Time for an unviewed cell to regain most of its belief, s.
    pub staleness_s: f64,
    /// Search flight altitude (above the obstacle robots' poles), m.
    pub altitude_m: f64,
    /// Time over the search point, s.
    pub dwell_s: f64,
    /// Robots a search must expect to find when nothing else is worth doing.
    pub min_found: f64,
    /// Keep this far inside the arena's edges when searching, m.
    pub edge_margin_m: f64,
}

impl Default for SearchParams {
    fn default() -> Self {
        SearchParams { reacquire_radius_m: 1.5, confident_found: 0.5, cell_m: 1.0, view_slope: 0.59, staleness_s: 20.0, altitude_m: 2.8, dwell_s: 1.0, min_found: 0.1, edge_margin_m: 1.5 }
    }
}

impl SearchParams {
    pub fn validate(&self) -> Result<(), String> {
        let positive = [("reacquire_radius_m", self.reacquire_radius_m), ("cell_m", self.cell_m), ("view_slope", self.view_slope), ("staleness_s", self.staleness_s), ("altitude_m", self.altitude_m)];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0 && v <= 1e3) {
                return Err(format!("search.{name} must be in (0, 1000] (got {v})"));
            }
        }
        if self.cell_m < 0.1 {
            return Err(format!("search.cell_m must be at least 0.1 m (got {})", self.cell_m));
        }
        for (name, v) in [("dwell_s", self.dwell_s), ("min_found", self.min_found), ("edge_margin_m", self.edge_margin_m)] {
            if !(v.is_finite() && (0.0..=1e3).contains(&v)) {
                return Err(format!("search.{name} must be in [0, 1000] (got {v})"));
            }
        }
        if !(0.0..=1.0).contains(&self.confident_found) {
            return Err(format!("search.confident_found must be in [0, 1] (got {})", self.confident_found));
        }
        Ok(())
    }
}

/// The chance that the drone finds robot `r` within `radius` of where its track predicts
/// it, `delay` s from now (1 for an exactly known robot).
pub fn found_probability(rules: &Rules, r: &RobotEstimate, delay: f64, radius: f64) -> f64 {
    let c = &r.position_covariance;
    let along = rules.robots.speed * delay.max(0.0) * r.heading_sigma;
    let var = 0.5 * (c[0] + c[2]) + along * along;
    if !(var > 0.0) {
        return 1.0;
    }
    1.0 - (-radius * radius / (2.0 * var)).exp()
}

/// The coverage map: when each cell was last in view.
#[derive(Clone, Debug)]
struct Coverage {
    n: usize,
    cell: f64,
    seen: Vec<f64>,
}

impl Coverage {
    fn new(size: f64, cell: f64) -> Coverage {
        let n = ((size / cell).ceil() as usize).clamp(1, 400);
        Coverage { n, cell: size / n as f64, seen: vec![f64::NEG_INFINITY; n * n] }
    }
    fn centre(&self, i: usize) -> Vector2<f64> {
        Vector2::new(((i % self.n) as f64 + 0.5) * self.cell, ((i / self.n) as f64 + 0.5) * self.cell)
    }
    /// The cells whose centre is within `r` of cell `i`'s.
    fn within(&self, i: usize, r: f64) -> impl Iterator<Item = usize> + '_ {
        let k = (r / self.cell).ceil() as i64;
        let (n, ix, iy) = (self.n as i64, (i % self.n) as i64, (i / self.n) as i64);
        let c = self.centre(i);
        (-k..=k).flat_map(move |dy| (-k..=k).map(move |dx| (ix + dx, iy + dy))).filter(move |&(x, y)| x >= 0 && y >= 0 && x < n && y < n).map(move |(x, y)| (y * n + x) as usize).filter(move |&j| (self.centre(j) - c).norm() <= r)
    }

    /// Marks the cells whose centre is within `r` of `p` as seen at `t`.
    fn view(&mut self, p: Vector2<f64>, r: f64, t: f64) {
        for i in 0..self.seen.len() {
            if (self.centre(i) - p).norm() <= r {
                self.seen[i] = t;
            }
        }
    }
}

/// A policy deciding on a camera's belief: the inner policy picks among the tracks (its
/// values weighed by their found probabilities), and a search flight is chosen when it is
/// worth more.
pub struct Searching {
    inner: Box<dyn Policy>,
    rules: Rules,
    predictor: ActionDelayPredictor,
    params: SearchParams,
    coverage: Coverage,
}

impl Searching {
    pub fn new(mut inner: Box<dyn Policy>, rules: Rules, predictor: ActionDelayPredictor, params: SearchParams) -> Searching {
        inner.set_belief(Some(params.reacquire_radius_m));
        let coverage = Coverage::new(rules.arena.size, params.cell_m);
        Searching { inner, rules, predictor, params, coverage }
    }

    /// Out of the arena (its fate known), or tracked well enough to be found.
    fn confident(&self, r: &RobotEstimate) -> bool {
        r.status != RobotStatus::Active || found_probability(&self.rules, r, 0.0, self.params.reacquire_radius_m) >= self.params.confident_found
    }

    fn view_radius(&self, z: f64) -> f64 {
        ((z - self.rules.robots.height).max(0.0)) * self.params.view_slope
    }

    /// The best search point: (point, expected robots found there, the flight's delay).
    fn best_search(&self, arena: &ArenaEstimate) -> Option<(Vector2<f64>, f64, f64)> {
        let t = arena.t;
        let rr = &self.rules.robots;
        let (known, uncertain): (Vec<&RobotEstimate>, Vec<&RobotEstimate>) = arena.robots.iter().partition(|r| self.confident(r));
        let accounted = known.len();
        let unaccounted = rr.count.saturating_sub(accounted + uncertain.len()) as f64;
        let cov = &self.coverage;
        let weight: Vec<f64> = cov.seen.iter().map(|&s| if s == f64::NEG_INFINITY { 1.0 } else { 1.0 - (-(t - s) / self.params.staleness_s).exp() }).collect();
        let total: f64 = weight.iter().sum();
        let mut mass: Vec<f64> = if total > 0.0 { weight.iter().map(|w| unaccounted * w / total).collect() } else { vec![0.0; weight.len()] };
        // A poorly tracked robot: its mass around its track (within two sigma, at least a
        // cell), by the cells' staleness.
        for r in uncertain {
            let sigma = (0.5 * (r.position_covariance[0] + r.position_covariance[2])).max(0.0).sqrt();
            let reach = (2.0 * sigma).max(cov.cell);
            let cells: Vec<usize> = (0..mass.len()).filter(|&i| (cov.centre(i) - r.pos).norm() <= reach).collect();
            let w: f64 = cells.iter().map(|&i| weight[i].max(1e-3)).sum();
            for &i in &cells {
                mass[i] += weight[i].max(1e-3) / w;
            }
        }
        let found_total: f64 = mass.iter().sum();
        if found_total <= 0.0 {
            return None;
        }
        let view = self.view_radius(self.params.altitude_m);
        let drone = arena.drone.pos.xy();
        let (lo, hi) = (self.params.edge_margin_m, self.rules.arena.size - self.params.edge_margin_m);
        let mut best: Option<(Vector2<f64>, f64, f64, f64)> = None;
        for i in 0..mass.len() {
            let p = cov.centre(i);
            if p.x < lo || p.x > hi || p.y < lo || p.y > hi {
                continue;
            }
            let found: f64 = cov.within(i, view).map(|j| mass[j]).sum();
            if found <= 0.0 {
                continue;
            }
            let delay = self.predictor.cruise_intercept_s + self.predictor.cruise_s_per_m * (p - drone).norm() + self.params.dwell_s;
            let rate = found / delay;
            if best.is_none_or(|b| rate > b.3) {
                best = Some((p, found, delay, rate));
            }
        }
        best.map(|(p, f, d, _)| (p, f, d))
    }
}

impl Policy for Searching {
    fn name(&self) -> PolicyName {
        self.inner.name()
    }

    fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
        let view = self.view_radius(arena.drone.pos.z);
        self.coverage.view(arena.drone.pos.xy(), view, arena.t);
        // The inner policy on the tracks it can find.
        let mut known = arena.clone();
        known.robots.retain(|r| self.confident(r));
        let best = self.inner.decide(&known);
        let Some((point, found, delay)) = self.best_search(arena) else { return best };
        let acting = best.target.is_some() && best.action != Action::None && best.expected_reward > 0.0;
        let search = if acting { found * best.predicted_delay / (best.predicted_delay + delay) > 1.0 } else { found >= self.params.min_found };
        if search {
            Decision { t: arena.t, target: None, action: Action::None, predicted_delay: delay, expected_reward: found, search: Some(nalgebra::Vector3::new(point.x, point.y, self.params.altitude_m)) }
        } else {
            best
        }
    }

    fn set_belief(&mut self, radius: Option<f64>) {
        self.inner.set_belief(radius);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::interfaces::DroneState;
    use nalgebra::Vector3;

    fn robot(id: u32, x: f64, y: f64, var: f64) -> RobotEstimate {
        RobotEstimate { id, pos: Vector2::new(x, y), heading: 0.0, turning: false, turn_remaining: 0.0, time_in_period: 0.0, time_in_period_sigma: 0.0, status: RobotStatus::Active, last_seen: 0.0, position_covariance: [var, 0.0, var], heading_sigma: 0.0 }
    }

    #[test]
    fn found_probability_is_the_gaussian_disc() {
        let rules = Rules::iarc();
        // sigma 1 m, radius 1.5 m: 1 - exp(-1.125).
        let p = found_probability(&rules, &robot(0, 5.0, 5.0, 1.0), 0.0, 1.5);
        assert!((p - (1.0 - (-1.125f64).exp())).abs() < 1e-12);
        // An exact estimate is found for sure; heading doubt grows with the delay.
        assert_eq!(found_probability(&rules, &robot(0, 5.0, 5.0, 0.0), 0.0, 1.5), 1.0);
        let mut r = robot(0, 5.0, 5.0, 0.01);
        r.heading_sigma = 0.5;
        assert!(found_probability(&rules, &r, 10.0, 1.5) < found_probability(&rules, &r, 1.0, 1.5));
    }

    struct Fixed(Decision);
    impl Policy for Fixed {
        fn name(&self) -> PolicyName {
            PolicyName::Rollout
        }
        fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
            Decision { t: arena.t, ..self.0 }
        }
    }

    fn predictor() -> ActionDelayPredictor {
        ActionDelayPredictor { cruise_intercept_s: 0.5, cruise_s_per_m: 0.35, track_s: 1.0, approach_head_s: 2.0, approach_top_s: 1.5, detour_clearance_m: 0.0, detour_s_per_m: 0.0 }
    }

    fn arena(robots: Vec<RobotEstimate>) -> ArenaEstimate {
        ArenaEstimate { t: 30.0, robots, obstacles: vec![], drone: DroneState { t: 30.0, pos: Vector3::new(10.0, 10.0, 3.0), vel: Vector3::zeros(), yaw: 0.0 } }
    }

    /// Nothing known and nothing to do: the drone searches, away from where it has just
    /// looked; with every robot tracked well it never does.
    #[test]
    fn it_searches_where_it_has_not_looked_and_not_when_all_are_known() {
        let rules = Rules::iarc();
        let mut s = Searching::new(Box::new(Fixed(Decision::wait(0.0))), rules.clone(), predictor(), SearchParams::default());
        let d = s.decide(&arena(vec![]));
        let p = d.search.expect("a search with ten robots unaccounted").xy();
        let view = (3.0 - rules.robots.height) * 0.59;
        assert!((p - Vector2::new(10.0, 10.0)).norm() > view, "not where it stands and sees: {p}");
        assert!(d.expected_reward > 0.0 && d.predicted_delay > 0.0);
        let all: Vec<RobotEstimate> = (0..10).map(|i| robot(i, 2.0 + f64::from(i), 8.0, 0.01)).collect();
        assert_eq!(s.decide(&arena(all)).search, None);
    }

    /// A good action on a known robot beats a search expecting to find less than one
    /// robot; a robot lost in the uncertainty is searched for near its track.
    #[test]
    fn a_worthwhile_action_beats_a_thin_search_and_a_lost_track_is_looked_for() {
        let rules = Rules::iarc();
        let act = Decision::act(0.0, 3, Action::Top, 4.0, 2.0);
        let mut known: Vec<RobotEstimate> = (0..10).map(|i| robot(i, 2.0 + f64::from(i), 8.0, 0.01)).collect();
        let mut s = Searching::new(Box::new(Fixed(act)), rules.clone(), predictor(), SearchParams::default());
        assert_eq!(s.decide(&arena(known.clone())).target, Some(3));
        // Robot 9's track has grown to 3 m: its mass is all the search expects to find,
        // under one robot, so the action still wins; with nothing to do, it is looked for.
        known[9] = robot(9, 16.0, 16.0, 9.0);
        assert_eq!(s.decide(&arena(known.clone())).target, Some(3));
        let mut idle = Searching::new(Box::new(Fixed(Decision::wait(0.0))), rules, predictor(), SearchParams::default());
        let p = idle.decide(&arena(known)).search.expect("a search for the lost robot").xy();
        // Within its two sigma (where its mass is), on the side nearest the drone (the
        // most mass per second of flight).
        let off = p - Vector2::new(16.0, 16.0);
        assert!(off.norm() < 6.0 && off.x < 0.0 && off.y < 0.0, "near its track, towards the drone: {p}");
    }
}
