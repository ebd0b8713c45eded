//! The paper's Fig. 5: cruise time against distance, with and without a moving obstacle
//! robot in the way, beside the action-delay predictor's cruise bound (eq. 25). Each
//! scenario is flown twice, the same geometry and seeds, once with one obstacle robot timed
//! to cross the straight path at its midpoint and once with none, by the node set's
//! steppers in process (the real sensor, estimator, planner and vehicle model).

use nalgebra::{Vector2, Vector3};
use rand::Rng;
use rayon::prelude::*;
use serde::Serialize;

use game_model::rng::{child, stream, Stream};
use game_model::{obstacle, Action, GroundRobot, ObstacleRobot};
use sim_plant::{Drone, World};

use crate::delay_fit::fly_one;
use crate::game::LoopConfig;

/// One scenario, flown with and without the obstacle robot.
#[derive(Clone, Debug, Serialize)]
pub struct CruisePair {
    pub index: u64,
    /// Drone-target distance at the decision, m.
    pub distance: f64,
    /// Cruise phase durations, s (none: the flight did not accomplish its action).
    pub cruise_clear_s: Option<f64>,
    pub cruise_obstacle_s: Option<f64>,
    /// The drone's smallest gap to the obstacle robot in the flight with it, m.
    pub clearance_m: Option<f64>,
}

/// The scenario `index` of `seed`: a top touch on a robot `distance` (2..10 m) from the
/// drone at cruise altitude, the path's midpoint on the obstacle robots' circle; the
/// obstacle robot's start chosen so that it is at the midpoint when a straight cruise at
/// cruise speed would be.
fn scenario(cfg: &LoopConfig, seed: u64, index: u64, with_obstacle: bool) -> (World, f64) {
    let rules = &cfg.rules;
    let size = rules.arena.size;
    let or = &rules.obstacles;
    let mut rng = stream(seed, Stream::Scenario, index);
    let centre = Vector2::new(size / 2.0, size / 2.0);
    loop {
        let distance = rng.gen_range(2.0..10.0);
        let angle = rng.gen_range(0.0..std::f64::consts::TAU);
        let dir_angle = rng.gen_range(0.0..std::f64::consts::TAU);
        let mid = centre + Vector2::new(angle.cos(), angle.sin()) * or.circle_radius;
        let dir = Vector2::new(dir_angle.cos(), dir_angle.sin());
        let (drone_xy, target) = (mid - dir * distance / 2.0, mid + dir * distance / 2.0);
        let inside = |p: Vector2<f64>| p.x > 1.5 && p.y > 1.5 && p.x < size - 1.5 && p.y < size - 1.5;
        if !inside(drone_xy) || !inside(target) {
            continue;
        }
        let heading = rng.gen_range(0.0..std::f64::consts::TAU);
        let rr = &rules.robots;
        let t0 = rr.reversal_interval * rng.gen_range(1..10) as f64 + rng.gen_range(0.0..rr.reversal_interval);
        let robot = GroundRobot::natural(0, target, heading, t0, rr, child(&mut rng));
        let mut drone = Drone::landed_at(drone_xy);
        drone.pos = Vector3::new(drone_xy.x, drone_xy.y, cfg.planner_params().cruise_altitude);
        let mut solo = rules.clone();
        solo.robots.count = 1;
        solo.obstacles.count = usize::from(with_obstacle);
        let t_mid = distance / 2.0 / cfg.planner_params().cruise_speed;
        let obstacles = if with_obstacle { vec![ObstacleRobot { id: 0, angle: angle - or.direction * or.speed / or.circle_radius * t_mid, stopped: false }] } else { vec![] };
        debug_assert!(!with_obstacle || (obstacle::position_at_angle(or, &rules.arena, angle) - mid).norm() < 1e-9);
        return (World::from_parts(solo, t0, vec![robot], obstacles, drone), distance);
    }
}

/// `n` scenarios of `seed`, each flown clear and with the obstacle robot.
pub fn cruise_pairs(cfg: &LoopConfig, n: usize, seed: u64) -> Vec<CruisePair> {
    (0..n as u64)
        .into_par_iter()
        .map(|index| {
            let (clear, distance) = scenario(cfg, seed, index, false);
            let (with, _) = scenario(cfg, seed, index, true);
            let sensor_seed = seed ^ index.rotate_left(17);
            let a = fly_one(cfg, clear, Action::Top, sensor_seed);
            let b = fly_one(cfg, with, Action::Top, sensor_seed);
            CruisePair {
                index,
                distance,
                cruise_clear_s: a.map(|f| f.status.phase_durations[0]),
                cruise_obstacle_s: b.map(|f| f.status.phase_durations[0]),
                clearance_m: b.and_then(|f| f.score.min_obstacle_clearance),
            }
        })
        .collect()
}

/// One configuration of the figure: a vehicle model flown by a cruise, its refitted
/// predictor and its flights.
#[derive(Clone, Debug, Serialize)]
pub struct CruiseConfig {
    pub vehicle: sim_plant::VehicleModelName,
    pub cruise: trajectory_planner::CruiseMode,
    /// The predictor fitted on this vehicle and cruise (the cached fit, 2 x 400 flights of
    /// every action) and eq. 25's coverage on its fresh flights.
    pub predictor: game_model::ActionDelayPredictor,
    pub coverage_fresh: f64,
    pub pairs: Vec<CruisePair>,
}

/// The figure (`shepherd repro cruise`): every vehicle model with each cruise on the iarc
/// rules, `flights` scenario pairs of `seed` each; writes `cruise.json`, `fig5.png`/`.svg`
/// and `cruise.md` into `out`, and returns the Markdown.
pub fn figure(out: &std::path::Path, flights: usize, seed: u64) -> anyhow::Result<String> {
    use anyhow::Context;
    use sim_plant::VehicleModelName;
    use trajectory_planner::CruiseMode;
    let mut configs = Vec::new();
    for vehicle in [VehicleModelName::Point, VehicleModelName::Quadrotor] {
        for cruise in [CruiseMode::Field, CruiseMode::Mppi] {
            let mut cfg = LoopConfig::new(game_model::Rules::iarc());
            cfg.nodes.sim_plant.vehicle_model = vehicle;
            cfg.nodes.trajectory_planner.planner.cruise = cruise;
            let path = crate::assets::cached_predictor(&cfg)?;
            let file = pipeline::decider::assets::PredictorFile::load(&path, &cfg.rules)?;
            configs.push(CruiseConfig { vehicle, cruise, predictor: file.predictor, coverage_fresh: file.coverage_fresh, pairs: cruise_pairs(&cfg, flights, seed) });
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    crate::assets::write_atomic(&out.join("cruise.json"), serde_json::to_string_pretty(&configs)?.as_bytes())?;
    let name = |c: &CruiseConfig| format!("{} / {}", c.vehicle.as_str(), c.cruise.as_str());
    let panels: Vec<crate::plot::CruisePanel> = configs
        .iter()
        .map(|c| crate::plot::CruisePanel {
            title: format!("{} cruise (iarc rules)", name(c)),
            clear: c.pairs.iter().filter_map(|p| Some((p.distance, p.cruise_clear_s?))).collect(),
            obstacle: c.pairs.iter().filter_map(|p| Some((p.distance, p.cruise_obstacle_s?))).collect(),
            bound: (c.predictor.cruise_intercept_s, c.predictor.cruise_s_per_m),
        })
        .collect();
    crate::plot::cruise_times(out, "fig5", &panels)?;
    let mut md = String::from("| vehicle / cruise | refitted t_cr(d) | eq. 25 covers (fresh flights, every action) | pairs with both flown | mean cruise, clear / with the obstacle robot, s | extra with it (paired), s | clear cruises under the bound | obstructed cruises under it | closest to the obstacle robot, m |\n|---|---|---|---|---|---|---|---|---|\n");
    for c in &configs {
        let both: Vec<(f64, f64, f64)> = c.pairs.iter().filter_map(|p| Some((p.distance, p.cruise_clear_s?, p.cruise_obstacle_s?))).collect();
        let bound = |d: f64| c.predictor.cruise_intercept_s + c.predictor.cruise_s_per_m * d;
        let clear: Vec<f64> = both.iter().map(|b| b.1).collect();
        let with: Vec<f64> = both.iter().map(|b| b.2).collect();
        let extra: Vec<f64> = both.iter().map(|b| b.2 - b.1).collect();
        let (mc, _) = crate::batch::mean_ci95(&clear);
        let (mw, _) = crate::batch::mean_ci95(&with);
        let (me, he) = crate::batch::mean_ci95(&extra);
        let under = |f: &dyn Fn(&(f64, f64, f64)) -> f64| 100.0 * both.iter().filter(|b| f(b) <= bound(b.0)).count() as f64 / both.len().max(1) as f64;
        let closest = c.pairs.iter().filter_map(|p| p.clearance_m).fold(f64::INFINITY, f64::min);
        md.push_str(&format!(
            "| {} | {:.2} s + {:.3} s/m d | {:.1} % | {} of {} | {mc:.2} / {mw:.2} | {me:+.2} ± {he:.2} | {:.0} % | {:.0} % | {closest:.2} |\n",
            name(c),
            c.predictor.cruise_intercept_s,
            c.predictor.cruise_s_per_m,
            100.0 * c.coverage_fresh,
            both.len(),
            c.pairs.len(),
            under(&|b| b.1),
            under(&|b| b.2),
        ));
    }
    crate::assets::write_atomic(&out.join("cruise.md"), md.as_bytes())?;
    Ok(md)
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::Rules;

    /// The obstacle robot is where the scenario says when a straight cruise would be at
    /// the midpoint, and the two flights of a pair share everything else.
    #[test]
    fn the_obstacle_robot_meets_the_straight_path_at_its_midpoint() {
        let cfg = LoopConfig::new(Rules::iarc());
        for index in 0..20 {
            let (with, d) = scenario(&cfg, 3, index, true);
            let (clear, d2) = scenario(&cfg, 3, index, false);
            assert_eq!(d, d2);
            assert_eq!((with.drone.pos, with.robots[0].pos), (clear.drone.pos, clear.robots[0].pos));
            assert!(clear.obstacles.is_empty());
            let mid = (with.drone.pos.xy() + with.robots[0].pos) / 2.0;
            let mut o = with.obstacles[0].clone();
            o.advance(&cfg.rules.obstacles, d / 2.0 / cfg.planner_params().cruise_speed);
            assert!((o.position(&cfg.rules.obstacles, &cfg.rules.arena) - mid).norm() < 1e-9);
        }
    }

    /// With the obstacle robot in the way the cruise takes longer on average (it goes round
    /// it), and keeps clear of it.
    #[test]
    fn an_obstacle_in_the_way_lengthens_the_cruise_and_is_kept_clear_of() {
        let cfg = LoopConfig::new(Rules::iarc());
        let pairs = cruise_pairs(&cfg, 16, 5);
        let both: Vec<(f64, f64)> = pairs.iter().filter_map(|p| Some((p.cruise_clear_s?, p.cruise_obstacle_s?))).collect();
        assert!(both.len() >= 12, "{pairs:?}");
        let extra: f64 = both.iter().map(|(a, b)| b - a).sum::<f64>() / both.len() as f64;
        assert!(extra > 0.05, "mean extra cruise {extra} s: {pairs:?}");
        assert!(pairs.iter().filter_map(|p| p.clearance_m).all(|c| c > 0.0), "{pairs:?}");
    }
}
