//! Detection sensor model: every robot still in the arena seen with Gaussian noise on
//! position and heading (full observability; a camera with a limited view comes later). It
//! sees the ground truth, not the world: the `sim_sensor` node runs it on `/sim/ground_truth`.

use nalgebra::Vector2;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use game_model::rng::{stream, SimRng, Stream};
use game_model::{wrap_2pi, ArenaEstimate, DroneState, ObstacleDetection, RobotDetection};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
/// The sensor's noise (its rate is the set's sensor clock, `sensor_rate_hz`: the node
/// that drives the sensor decides when it observes).
pub struct SensorParams {
    /// Position noise sigma, m.
    pub sigma_pos: f64,
    /// Heading noise sigma, rad.
    pub sigma_heading: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams { sigma_pos: 0.05, sigma_heading: 0.03 }
    }
}

/// One sensor frame.
#[derive(Clone, Debug, PartialEq)]
pub struct SensorFrame {
    pub robots: Vec<RobotDetection>,
    pub obstacles: Vec<ObstacleDetection>,
    pub drone: DroneState,
}

pub struct Sensor {
    params: SensorParams,
    rng: SimRng,
    pos_noise: Normal<f64>,
    heading_noise: Normal<f64>,
}

impl Sensor {
    pub fn new(params: SensorParams, seed: u64) -> Sensor {
        let pos_noise = Normal::new(0.0, params.sigma_pos.max(0.0)).expect("sigma >= 0");
        let heading_noise = Normal::new(0.0, params.sigma_heading.max(0.0)).expect("sigma >= 0");
        Sensor { params, rng: stream(seed, Stream::Sensor, 0), pos_noise, heading_noise }
    }

    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// A frame of what `truth` (the world as it is: `World::truth`, or a ground-truth
    /// message) shows: each robot still in the arena, and each obstacle robot, with noise.
    pub fn observe(&mut self, truth: &ArenaEstimate) -> SensorFrame {
        let t = truth.t;
        let robots = truth
            .robots
            .iter()
            .filter(|r| r.status.in_arena())
            .map(|r| RobotDetection {
                id: r.id,
                t,
                pos: r.pos + Vector2::new(self.pos_noise.sample(&mut self.rng), self.pos_noise.sample(&mut self.rng)),
                heading: wrap_2pi(r.heading + self.heading_noise.sample(&mut self.rng)),
            })
            .collect();
        let obstacles = truth
            .obstacles
            .iter()
            .map(|o| ObstacleDetection { id: o.id, t, pos: o.pos + Vector2::new(self.pos_noise.sample(&mut self.rng), self.pos_noise.sample(&mut self.rng)) })
            .collect();
        SensorFrame { robots, obstacles, drone: truth.drone }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::PresetName;
    use crate::World;

    /// Detections carry zero-mean Gaussian noise of the configured spread; zero spread is exact.
    #[test]
    fn noise_has_the_configured_spread() {
        let world = World::new(PresetName::Iarc.rules(), 4);
        let params = SensorParams { sigma_pos: 0.05, sigma_heading: 0.03 };
        let mut sensor = Sensor::new(params.clone(), 9);
        let (mut ex, mut ex2, mut eh2, mut n) = (0.0, 0.0, 0.0, 0.0);
        for _ in 0..2000 {
            let f = sensor.observe(&world.truth());
            for (d, r) in f.robots.iter().zip(&world.robots) {
                let e = d.pos.x - r.pos.x;
                ex += e;
                ex2 += e * e;
                eh2 += game_model::wrap_pi(d.heading - r.heading()).powi(2);
                n += 1.0;
            }
        }
        let (mean, sd, sdh) = (ex / n, (ex2 / n).sqrt(), (eh2 / n).sqrt());
        assert!(mean.abs() < 0.003, "mean position error {mean}");
        assert!((sd / params.sigma_pos - 1.0).abs() < 0.05, "position spread {sd}, configured {}", params.sigma_pos);
        assert!((sdh / params.sigma_heading - 1.0).abs() < 0.05, "heading spread {sdh}, configured {}", params.sigma_heading);
        let mut exact = Sensor::new(SensorParams { sigma_pos: 0.0, sigma_heading: 0.0, ..params }, 9);
        let f = exact.observe(&world.truth());
        assert!(f.robots.iter().zip(&world.robots).all(|(d, r)| d.pos == r.pos));
        assert_eq!(f.obstacles.len(), world.obstacles.len());
    }
}
