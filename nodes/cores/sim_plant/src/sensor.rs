//! Detection sensor model: every robot still in the arena seen with Gaussian noise on
//! position and heading (full observability; a camera with a limited view comes later).

use nalgebra::Vector2;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use game_model::rng::{stream, SimRng, Stream};
use game_model::{wrap_2pi, DroneState, ObstacleDetection, RobotDetection};

use crate::world::World;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorParams {
    /// Detections per second.
    pub rate_hz: f64,
    /// Position noise sigma, m.
    pub sigma_pos: f64,
    /// Heading noise sigma, rad.
    pub sigma_heading: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams { rate_hz: 10.0, sigma_pos: 0.05, sigma_heading: 0.03 }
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

    pub fn observe(&mut self, world: &World) -> SensorFrame {
        let t = world.t;
        let robots = world
            .robots
            .iter()
            .filter(|r| r.status.in_arena())
            .map(|r| RobotDetection {
                id: r.id as u32,
                t,
                pos: r.pos + Vector2::new(self.pos_noise.sample(&mut self.rng), self.pos_noise.sample(&mut self.rng)),
                heading: wrap_2pi(r.heading() + self.heading_noise.sample(&mut self.rng)),
            })
            .collect();
        let (or, ar) = (&world.rules.obstacles, &world.rules.arena);
        let obstacles = world
            .obstacles
            .iter()
            .map(|o| ObstacleDetection {
                id: o.id as u32,
                t,
                pos: o.position(or, ar) + Vector2::new(self.pos_noise.sample(&mut self.rng), self.pos_noise.sample(&mut self.rng)),
            })
            .collect();
        SensorFrame { robots, obstacles, drone: world.drone.state(t) }
    }
}
