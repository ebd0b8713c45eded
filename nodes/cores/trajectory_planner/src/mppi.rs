//! Path-integral (MPPI) cruise: the paper's cruise controller (Sec. VI, Fig. 5, after Kappen
//! and Gomez et al.). Each control step samples `samples` sequences of velocity commands
//! over the horizon around the previous step's plan, rolls each through the vehicle model
//! (the game's drone: a first-order velocity response with its acceleration and speed
//! limits), costs it, and moves the plan toward the low-cost samples with the path-integral
//! weights exp(-S / lambda). The cost: distance to the intercept point at each step (time
//! to intercept), clearance from each obstacle robot's predicted path, the arena's bounds,
//! the cruise altitude, the floor and the ceiling, and the information-theoretic control
//! term. Seeded: the noise of a step comes from (seed, step number), so a game is the same
//! in process and over DDS.

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use game_model::rng::{stream, Stream};
use game_model::{obstacle, Rules};

/// MPPI settings (the planner's `mppi` group).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MppiParams {
    /// Sampled control sequences per control step.
    pub samples: usize,
    /// Horizon, s, cut into steps of `step_s`.
    pub horizon_s: f64,
    pub step_s: f64,
    /// Standard deviation of the sampled velocity commands around the plan, m/s (per axis;
    /// the vertical one is a quarter of it).
    pub noise: f64,
    /// Temperature lambda of the path-integral weights.
    pub temperature: f64,
    /// Weight of the distance to the intercept point, per m and step.
    pub goal_weight: f64,
    /// Obstacle robots: the cost grows as (clearance - distance)^2 inside `clearance_m`,
    /// and a sample that comes within the planner's `safety_radius` of one pays `collision`.
    pub clearance_m: f64,
    pub obstacle_weight: f64,
    pub collision: f64,
    /// Arena bounds: the cost grows as the square of the distance past `bounds_margin_m`
    /// inside the edges.
    pub bounds_margin_m: f64,
    pub bounds_weight: f64,
    /// Altitude: squared distance from the cruise altitude, and a steep cost within
    /// `ceiling_margin_m` of the ceiling or below `floor_margin_m` of the ground.
    pub altitude_weight: f64,
    pub ceiling_margin_m: f64,
    pub floor_margin_m: f64,
    /// Seed of the sampling noise.
    pub seed: u64,
}

impl Default for MppiParams {
    fn default() -> Self {
        MppiParams {
            samples: 128,
            horizon_s: 2.0,
            step_s: 0.1,
            noise: 1.0,
            temperature: 1.0,
            goal_weight: 10.0,
            clearance_m: 1.8,
            obstacle_weight: 400.0,
            collision: 1e5,
            bounds_margin_m: 0.5,
            bounds_weight: 500.0,
            altitude_weight: 50.0,
            ceiling_margin_m: 0.3,
            floor_margin_m: 0.5,
            seed: 1,
        }
    }
}

impl MppiParams {
    pub fn validate(&self) -> Result<(), (String, f64, &'static str)> {
        let positive = [
            ("mppi.horizon_s", self.horizon_s),
            ("mppi.step_s", self.step_s),
            ("mppi.noise", self.noise),
            ("mppi.temperature", self.temperature),
            ("mppi.clearance_m", self.clearance_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err((name.into(), v, "must be a positive number"));
            }
        }
        let non_negative = [
            ("mppi.goal_weight", self.goal_weight),
            ("mppi.obstacle_weight", self.obstacle_weight),
            ("mppi.collision", self.collision),
            ("mppi.bounds_margin_m", self.bounds_margin_m),
            ("mppi.bounds_weight", self.bounds_weight),
            ("mppi.altitude_weight", self.altitude_weight),
            ("mppi.ceiling_margin_m", self.ceiling_margin_m),
            ("mppi.floor_margin_m", self.floor_margin_m),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err((name.into(), v, "must be a number >= 0"));
            }
        }
        if !(1..=100_000).contains(&self.samples) {
            return Err(("mppi.samples".into(), self.samples as f64, "must be 1 to 100000"));
        }
        let steps = self.horizon_s / self.step_s;
        if !(1.0..=1000.0).contains(&steps) {
            return Err(("mppi.horizon_s".into(), self.horizon_s, "must hold 1 to 1000 steps of step_s"));
        }
        Ok(())
    }

    /// Steps in the horizon.
    pub fn steps(&self) -> usize {
        (self.horizon_s / self.step_s).round().max(1.0) as usize
    }
}

/// What a cruise step knows: the drone, where it should get to over time, and the
/// obstacle robots now.
pub struct CruiseProblem<'a> {
    pub pos: Vector3<f64>,
    pub vel: Vector3<f64>,
    /// The intercept point the drone should be at, for a time ahead, s.
    pub goal: &'a dyn Fn(f64) -> Vector2<f64>,
    /// Obstacle robots' positions now.
    pub obstacles: &'a [Vector2<f64>],
    pub cruise_altitude: f64,
    pub cruise_speed: f64,
    pub safety_radius: f64,
}

/// The sampler's plan, carried from step to step (warm start).
#[derive(Clone, Debug, Default)]
pub struct Mppi {
    plan: Vec<Vector3<f64>>,
}

/// The cost and the first command of one step, for tests and figures.
#[derive(Clone, Copy, Debug)]
pub struct MppiStep {
    pub command: Vector3<f64>,
    /// The lowest sample cost and the plan's effective sample size (1 / sum w^2).
    pub best_cost: f64,
    pub effective_samples: f64,
}

impl Mppi {
    /// Forgets the plan (a new cruise starts from hovering commands).
    pub fn reset(&mut self) {
        self.plan.clear();
    }

    /// One control step `step` (its number, for the noise): the velocity command to send.
    pub fn step(&mut self, rules: &Rules, p: &MppiParams, prob: &CruiseProblem, step: u64) -> MppiStep {
        let n = p.steps();
        let h = p.step_s;
        if self.plan.len() != n {
            let toward = (prob.goal)(0.0) - prob.pos.xy();
            let d = toward.norm();
            let v = if d > 1e-9 { toward / d * prob.cruise_speed } else { Vector2::zeros() };
            self.plan = vec![Vector3::new(v.x, v.y, 0.0); n];
        } else {
            // Shift by one step: the plan goes on where the last one left off.
            self.plan.rotate_left(1);
            let last = self.plan[n - 2];
            self.plan[n - 1] = last;
        }
        // The obstacle robots along the horizon, once for every sample.
        let obstacles: Vec<Vec<Vector2<f64>>> = (1..=n).map(|k| prob.obstacles.iter().map(|o| obstacle::predict_position(&rules.obstacles, &rules.arena, *o, k as f64 * h)).collect()).collect();
        let goals: Vec<Vector2<f64>> = (1..=n).map(|k| (prob.goal)(k as f64 * h)).collect();
        let mut rng = stream(p.seed, Stream::Mppi, step);
        let sigma = Vector3::new(p.noise, p.noise, 0.25 * p.noise);
        let mut noise: Vec<Vec<Vector3<f64>>> = Vec::with_capacity(p.samples);
        let mut costs: Vec<f64> = Vec::with_capacity(p.samples);
        for s in 0..p.samples {
            // Sample 0 is the plan itself (no noise): the plan is never lost to bad draws.
            // The noise as the limits leave it (a command past the speed limit is the limit).
            let eps: Vec<Vector3<f64>> = (0..n)
                .map(|k| {
                    if s == 0 {
                        Vector3::zeros()
                    } else {
                        let g: [f64; 3] = [rng.sample(StandardNormal), rng.sample(StandardNormal), rng.sample(StandardNormal)];
                        clamp_command(rules, prob.cruise_speed, self.plan[k] + Vector3::new(g[0] * sigma.x, g[1] * sigma.y, g[2] * sigma.z)) - self.plan[k]
                    }
                })
                .collect();
            let c = self.rollout_cost(rules, p, prob, &eps, &goals, &obstacles, &sigma);
            noise.push(eps);
            costs.push(c);
        }
        let best = costs.iter().copied().fold(f64::INFINITY, f64::min);
        let weights: Vec<f64> = costs.iter().map(|c| (-(c - best) / p.temperature).exp()).collect();
        let total: f64 = weights.iter().sum();
        let mut ess = 0.0;
        for k in 0..n {
            let mut du = Vector3::zeros();
            for (w, eps) in weights.iter().zip(&noise) {
                du += eps[k] * (w / total);
            }
            self.plan[k] = clamp_command(rules, prob.cruise_speed, self.plan[k] + du);
        }
        for w in &weights {
            ess += (w / total).powi(2);
        }
        MppiStep { command: self.plan[0], best_cost: best, effective_samples: 1.0 / ess }
    }

    #[allow(clippy::too_many_arguments)]
    fn rollout_cost(&self, rules: &Rules, p: &MppiParams, prob: &CruiseProblem, eps: &[Vector3<f64>], goals: &[Vector2<f64>], obstacles: &[Vec<Vector2<f64>>], sigma: &Vector3<f64>) -> f64 {
        let h = p.step_s;
        let dr = &rules.drone;
        let size = rules.arena.size;
        let mut x = prob.pos;
        let mut v = prob.vel;
        let mut cost = 0.0;
        for k in 0..eps.len() {
            let u = self.plan[k] + eps[k];
            // The vehicle: a first-order velocity response, limited in acceleration.
            let mut a = (u - v) / dr.velocity_time_constant;
            let an = a.norm();
            if an > dr.max_acceleration {
                a *= dr.max_acceleration / an;
            }
            v += a * h;
            x += v * h;
            let xy = x.xy();
            cost += p.goal_weight * (goals[k] - xy).norm();
            for o in &obstacles[k] {
                let d = (o - xy).norm();
                if d < prob.safety_radius {
                    cost += p.collision;
                }
                if d < p.clearance_m {
                    cost += p.obstacle_weight * (p.clearance_m - d).powi(2);
                }
            }
            for c in [xy.x, xy.y] {
                let inside = c.min(size - c);
                if inside < p.bounds_margin_m {
                    cost += p.bounds_weight * (p.bounds_margin_m - inside).powi(2);
                }
            }
            cost += p.altitude_weight * (x.z - prob.cruise_altitude).powi(2);
            if x.z > dr.max_altitude - p.ceiling_margin_m || x.z < p.floor_margin_m {
                cost += p.collision;
            }
            // The information-theoretic control term: lambda u' Sigma^-1 eps.
            let plan = self.plan[k];
            cost += p.temperature * (plan.x * eps[k].x / sigma.x.powi(2) + plan.y * eps[k].y / sigma.y.powi(2) + plan.z * eps[k].z / sigma.z.powi(2));
        }
        cost
    }
}

fn clamp_command(rules: &Rules, speed: f64, u: Vector3<f64>) -> Vector3<f64> {
    let mut u = u;
    let n = u.xy().norm();
    if n > speed {
        u.x *= speed / n;
        u.y *= speed / n;
    }
    u.z = u.z.clamp(-rules.drone.max_vertical_speed, rules.drone.max_vertical_speed);
    u
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fly(rules: &Rules, p: &MppiParams, start: Vector2<f64>, goal: Vector2<f64>, obstacles: &[Vector2<f64>], seconds: f64) -> (Vec<Vector3<f64>>, f64) {
        // The vehicle model the sampler assumes, stepped at 50 Hz with its commands.
        let mut m = Mppi::default();
        let mut x = Vector3::new(start.x, start.y, 1.6);
        let mut v = Vector3::zeros();
        let dt = 0.02;
        let mut path = vec![x];
        let mut min_clear = f64::INFINITY;
        let mut t = 0.0;
        let mut obs = obstacles.to_vec();
        for step in 0..(seconds / dt) as u64 {
            let g = move |_: f64| goal;
            let prob = CruiseProblem { pos: x, vel: v, goal: &g, obstacles: &obs, cruise_altitude: 1.6, cruise_speed: 3.0, safety_radius: 1.0 };
            let u = m.step(rules, p, &prob, step).command;
            let a = (u - v) / rules.drone.velocity_time_constant;
            let a = if a.norm() > rules.drone.max_acceleration { a * (rules.drone.max_acceleration / a.norm()) } else { a };
            v += a * dt;
            x += v * dt;
            t += dt;
            obs = obs.iter().map(|o| obstacle::predict_position(&rules.obstacles, &rules.arena, *o, dt)).collect();
            for o in &obs {
                min_clear = min_clear.min((o - x.xy()).norm());
            }
            path.push(x);
            if (x.xy() - goal).norm() < 0.3 {
                break;
            }
        }
        let _ = t;
        (path, min_clear)
    }

    #[test]
    fn reaches_the_goal_in_about_the_straight_line_time() {
        let rules = Rules::iarc();
        let p = MppiParams::default();
        let (path, _) = fly(&rules, &p, Vector2::new(3.0, 3.0), Vector2::new(13.0, 8.0), &[], 10.0);
        let end = path.last().unwrap();
        assert!((end.xy() - Vector2::new(13.0, 8.0)).norm() < 0.3, "{end:?}");
        // 11.2 m at 3 m/s is 3.7 s, plus speeding up and braking.
        let t = (path.len() - 1) as f64 * 0.02;
        assert!(t < 6.0, "{t} s");
        assert!(path.iter().all(|x| (x.z - 1.6).abs() < 0.3), "altitude held");
    }

    #[test]
    fn goes_around_an_obstacle_robot_in_the_way() {
        let rules = Rules::iarc();
        let p = MppiParams::default();
        // An obstacle robot on the straight line, on its circle round the centre.
        let c = Vector2::new(10.0, 10.0);
        let o = c + Vector2::new(rules.obstacles.circle_radius, 0.0);
        let (path, clear) = fly(&rules, &p, o - Vector2::new(0.0, 4.0), o + Vector2::new(0.0, 4.0), &[o], 12.0);
        assert!((path.last().unwrap().xy() - (o + Vector2::new(0.0, 4.0))).norm() < 0.5, "{:?}", path.last());
        assert!(clear > 1.0, "it kept the safety radius: {clear}");
        // Without the clearance cost, the collision cost alone keeps it about outside the
        // safety radius (the plan's first step is flown before the next look).
        let (_, clear) = fly(&rules, &MppiParams { obstacle_weight: 0.0, ..p.clone() }, o - Vector2::new(0.0, 4.0), o + Vector2::new(0.0, 4.0), &[o], 12.0);
        assert!(clear > 0.8, "the collision cost alone: {clear}");
    }

    #[test]
    fn the_same_seed_plans_the_same_and_bad_settings_are_named() {
        let rules = Rules::iarc();
        let p = MppiParams::default();
        let a = fly(&rules, &p, Vector2::new(2.0, 2.0), Vector2::new(9.0, 4.0), &[], 1.0).0;
        let b = fly(&rules, &p, Vector2::new(2.0, 2.0), Vector2::new(9.0, 4.0), &[], 1.0).0;
        assert_eq!(a, b);
        let other = fly(&rules, &MppiParams { seed: 2, ..p.clone() }, Vector2::new(2.0, 2.0), Vector2::new(9.0, 4.0), &[], 1.0).0;
        assert_ne!(a, other);
        assert!(MppiParams { samples: 0, ..p.clone() }.validate().unwrap_err().0.contains("samples"));
        assert!(MppiParams { temperature: f64::NAN, ..p.clone() }.validate().unwrap_err().0.contains("temperature"));
    }
}
