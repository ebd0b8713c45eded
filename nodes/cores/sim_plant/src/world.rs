//! The game world: ground robots, obstacle robots and the drone, stepped together.
//! Contacts come from geometry only (`game_model::contact`: eqs. 5-6, once per entry into
//! an area).

use nalgebra::Vector2;
use serde::Serialize;
use std::f64::consts::TAU;

use game_model::interfaces::horizontal;
use game_model::rng::{stream, Stream};
use game_model::contact::{contact_zones, within_reach, ContactLatch};
use game_model::{GroundRobot, ObstacleRobot, RobotStatus, Rules, TrajectorySetpoint};

use crate::drone::{Drone, PointVehicle, VehicleModel};

/// Something that happened in the game.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum GameEventKind {
    TopTouch { robot: usize },
    HeadTouch { robot: usize },
    /// A robot's bumper met another robot or an obstacle robot.
    Bump { robot: usize },
    Herded { robot: usize },
    Lost { robot: usize },
    Stalled { robot: usize },
    /// The drone touched an obstacle robot's pole.
    ObstacleCollision { obstacle: usize },
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GameEvent {
    pub t: f64,
    #[serde(flatten)]
    pub kind: GameEventKind,
}

/// The game's score so far.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Score {
    /// n_sum: robots across the green edge.
    pub herded: u32,
    pub lost: u32,
    pub stalled: u32,
    /// Drone-obstacle collisions.
    pub collisions: u32,
    /// d_sum = sum_i (y_i(0) - y_i(T)), m (paper Sec. VII).
    pub driven_distance: f64,
    /// The smallest horizontal gap between the drone's footprint and an obstacle robot's
    /// body while the drone was below the pole's top, m (negative: a collision); none in a
    /// game without obstacle robots or never below their poles.
    pub min_obstacle_clearance: Option<f64>,
}

#[derive(Clone, Debug)]
pub struct World {
    pub rules: Rules,
    /// Game time, s: always `time::from_nanos(t_ns)`.
    pub t: f64,
    /// Game time, ns (the plant's clock).
    pub t_ns: i64,
    pub robots: Vec<GroundRobot>,
    pub start_y: Vec<f64>,
    pub obstacles: Vec<ObstacleRobot>,
    pub drone: Drone,
    /// How the drone's body moves (the point vehicle unless `with_vehicle` says otherwise).
    vehicle: Box<dyn VehicleModel>,
    latches: Vec<ContactLatch>,
    obstacle_latch: Vec<bool>,
    min_clearance: Option<f64>,
    collisions: u32,
    events: Vec<GameEvent>,
}

impl World {
    /// The start of a game: robots evenly spaced on the start circle, facing outward;
    /// obstacle robots on their circle; the drone on the ground at its start point.
    pub fn new(rules: Rules, seed: u64) -> World {
        let n = rules.robots.count;
        let c = Vector2::new(rules.arena.size / 2.0, rules.arena.size / 2.0);
        let robots = (0..n)
            .map(|i| {
                let a = TAU * i as f64 / n as f64;
                let pos = c + Vector2::new(a.cos(), a.sin()) * rules.robots.start_radius;
                GroundRobot::natural(i, pos, a, 0.0, &rules.robots, stream(seed, Stream::GroundRobot, i as u64))
            })
            .collect();
        let obstacles = ObstacleRobot::start_all(&rules.obstacles);
        let drone = Drone::landed_at(Vector2::new(rules.drone.start[0], rules.drone.start[1]));
        World::from_parts(rules, 0.0, robots, obstacles, drone)
    }

    /// A world in any state (scenarios for fitting and tests).
    pub fn from_parts(rules: Rules, t: f64, robots: Vec<GroundRobot>, obstacles: Vec<ObstacleRobot>, drone: Drone) -> World {
        let start_y = robots.iter().map(|r| r.pos.y).collect();
        let t_ns = game_model::time::to_nanos(t);
        World {
            latches: vec![ContactLatch::default(); robots.len()],
            obstacle_latch: vec![false; obstacles.len()],
            min_clearance: None,
            rules,
            t: game_model::time::from_nanos(t_ns),
            t_ns,
            robots,
            start_y,
            obstacles,
            drone,
            vehicle: Box::new(PointVehicle),
            collisions: 0,
            events: Vec::new(),
        }
    }

    /// The same world with the drone moved by `vehicle`.
    pub fn with_vehicle(mut self, vehicle: Box<dyn VehicleModel>) -> World {
        self.vehicle = vehicle;
        self
    }

    /// The vehicle model's name.
    pub fn vehicle(&self) -> &'static str {
        self.vehicle.name()
    }

    /// The drone's full attitude and body rates, where its vehicle model has them (the
    /// quadrotor's; the point is level at its yaw).
    pub fn drone_attitude(&self) -> Option<crate::drone::BodyAttitude> {
        self.vehicle.attitude()
    }

    /// Every event so far.
    pub fn events(&self) -> &[GameEvent] {
        &self.events
    }

    pub fn active_robots(&self) -> usize {
        self.robots.iter().filter(|r| r.status == RobotStatus::Active).count()
    }

    pub fn score(&self) -> Score {
        let mut s = Score { collisions: self.collisions, min_obstacle_clearance: self.min_clearance, ..Score::default() };
        for (r, y0) in self.robots.iter().zip(&self.start_y) {
            match r.status {
                RobotStatus::Herded => s.herded += 1,
                RobotStatus::Lost => s.lost += 1,
                RobotStatus::Stalled => s.stalled += 1,
                RobotStatus::Active => {}
            }
            s.driven_distance += y0 - r.pos.y;
        }
        s
    }

    /// The true state of everything, in the estimator's output form (ground truth).
    pub fn truth(&self) -> game_model::ArenaEstimate {
        let rr = &self.rules.robots;
        let (or, ar) = (&self.rules.obstacles, &self.rules.arena);
        game_model::ArenaEstimate {
            t: self.t,
            robots: self
                .robots
                .iter()
                .map(|r| game_model::RobotEstimate {
                    id: r.id as u32,
                    pos: r.pos,
                    heading: r.heading(),
                    turning: r.is_turning(),
                    turn_remaining: r.turns.rotations().iter().map(|x| x.remaining * x.direction * rr.turn_rate()).sum(),
                    time_in_period: r.time_in_period(rr, self.t),
                    time_in_period_sigma: 0.0,
                    status: r.status,
                    last_seen: self.t,
                    position_covariance: [0.0; 3],
                    heading_sigma: 0.0,
                })
                .collect(),
            obstacles: self.obstacles.iter().map(|o| game_model::ObstacleEstimate { id: o.id as u32, pos: o.position(or, ar), vel: o.velocity(or) }).collect(),
            drone: self.drone.state(self.t),
        }
    }

    /// Whether the game is over: time is up or no robot can move any more.
    pub fn finished(&self) -> bool {
        self.t >= self.rules.arena.duration - 1e-9 || self.active_robots() == 0
    }

    /// Height of what is under the drone: a robot's top plate or the ground.
    fn floor_under_drone(&self) -> f64 {
        let p = horizontal(&self.drone.pos);
        let r = &self.rules.robots;
        for robot in &self.robots {
            if robot.status == RobotStatus::Active && (robot.pos - p).norm() < r.radius {
                return r.height;
            }
        }
        0.0
    }

    /// Advances the world by `dt` with the drone following `setpoint`. Returns the events
    /// of this step.
    pub fn step(&mut self, setpoint: &TrajectorySetpoint, dt: f64) -> &[GameEvent] {
        let first_event = self.events.len();
        let t0 = self.t;
        self.t_ns += game_model::time::to_nanos(dt);
        let t1 = game_model::time::from_nanos(self.t_ns);
        let dt = t1 - t0;
        let floor = self.floor_under_drone();
        self.vehicle.step(&mut self.drone, &self.rules.drone, setpoint, dt, floor);

        self.step_obstacles(dt);
        for robot in &mut self.robots {
            robot.advance(&self.rules.robots, t0, t1);
        }
        self.t = t1;
        if self.rules.robots.separate_overlaps {
            self.separate();
        }
        if self.rules.robots.bumper_collisions {
            self.bumpers();
        }
        self.drone_contacts();
        self.obstacle_collisions();
        let (size, margin) = (self.rules.arena.size, self.rules.arena.removal_margin);
        for robot in &mut self.robots {
            if let Some(status) = robot.check_exit_past(size, margin, self.rules.robots.exit_rule) {
                let robot_id = robot.id;
                let kind = match status {
                    RobotStatus::Herded => GameEventKind::Herded { robot: robot_id },
                    RobotStatus::Lost => GameEventKind::Lost { robot: robot_id },
                    _ => GameEventKind::Stalled { robot: robot_id },
                };
                self.events.push(GameEvent { t: t1, kind });
            }
        }
        &self.events[first_event..]
    }

    /// After the game: only the drone flies on (a flight stack lands and disarms it); the
    /// robots, the score and the events stay as the game left them.
    pub fn fly_after_game(&mut self, setpoint: &TrajectorySetpoint, dt: f64) {
        self.t_ns += game_model::time::to_nanos(dt);
        let t1 = game_model::time::from_nanos(self.t_ns);
        let floor = self.floor_under_drone();
        self.vehicle.step(&mut self.drone, &self.rules.drone, setpoint, t1 - self.t, floor);
        self.t = t1;
    }

    /// Applies `action` to robot `robot` directly, as the paper's ideal execution does
    /// (Alg. 1: the action takes effect at once on the true state, no flight); records the
    /// touch event. Returns whether the robot took it (an unknown or inactive robot does not).
    pub fn act(&mut self, robot: usize, action: game_model::Action) -> bool {
        let rr = &self.rules.robots;
        let Some(r) = self.robots.get_mut(robot) else { return false };
        if !game_model::apply_action(r, rr, action) {
            return false;
        }
        let kind = match action {
            game_model::Action::Head => GameEventKind::HeadTouch { robot },
            game_model::Action::Top => GameEventKind::TopTouch { robot },
            game_model::Action::None => return false,
        };
        self.events.push(GameEvent { t: self.t, kind });
        true
    }

    fn step_obstacles(&mut self, dt: f64) {
        let (or, ar) = (&self.rules.obstacles, &self.rules.arena);
        let reach = or.body_radius + self.rules.robots.radius + 0.02;
        let positions: Vec<Vector2<f64>> = self.obstacles.iter().map(|o| o.position(or, ar)).collect();
        let drone_landed = self.drone.pos.z <= self.rules.drone.head_block_max_altitude;
        let drone_xy = horizontal(&self.drone.pos);
        for k in 0..self.obstacles.len() {
            let o = &self.obstacles[k];
            let p = positions[k];
            let fwd = game_model::obstacle::velocity_at_angle(or, o.angle).normalize();
            let ahead = |q: Vector2<f64>, reach: f64| {
                let rel = q - p;
                rel.norm() < reach && rel.dot(&fwd) > 0.0
            };
            let mut blocked = self.robots.iter().any(|r| if or.stop_for_anything { r.status.in_arena() } else { r.status == RobotStatus::Active } && ahead(r.pos, reach));
            if or.stop_for_anything {
                blocked |= positions.iter().enumerate().any(|(j, q)| j != k && ahead(*q, 2.0 * or.body_radius + 0.02));
                blocked |= drone_landed && ahead(drone_xy, or.body_radius + self.rules.drone.radius + 0.02);
            }
            let o = &mut self.obstacles[k];
            o.stopped = blocked;
            o.advance(or, dt);
        }
    }

    /// Solid bodies: overlapping ground robots are pushed apart, each by half the overlap;
    /// a ground robot overlapping an obstacle robot (which keeps to its circle) is pushed
    /// out of it.
    fn separate(&mut self) {
        let rr = &self.rules.robots;
        let (or, ar) = (&self.rules.obstacles, &self.rules.arena);
        let n = self.robots.len();
        for i in 0..n {
            for j in i + 1..n {
                if self.robots[i].status != RobotStatus::Active || self.robots[j].status != RobotStatus::Active {
                    continue;
                }
                let rel = self.robots[j].pos - self.robots[i].pos;
                let d = rel.norm();
                let overlap = 2.0 * rr.radius - d;
                if overlap > 0.0 {
                    let u = if d > 1e-9 { rel / d } else { Vector2::new(1.0, 0.0) };
                    self.robots[i].pos -= u * (overlap / 2.0);
                    self.robots[j].pos += u * (overlap / 2.0);
                }
            }
        }
        for o in &self.obstacles {
            let q = o.position(or, ar);
            for r in self.robots.iter_mut().filter(|r| r.status == RobotStatus::Active) {
                let rel = r.pos - q;
                let d = rel.norm();
                let overlap = rr.radius + or.body_radius - d;
                if overlap > 0.0 {
                    let u = if d > 1e-9 { rel / d } else { Vector2::new(1.0, 0.0) };
                    r.pos += u * overlap;
                }
            }
        }
    }

    /// Front bumpers: a robot that meets another robot or an obstacle robot in its front
    /// half reverses (firmware `trgtCrash`; ignored while reversing in the iarc rules).
    fn bumpers(&mut self) {
        let rr = &self.rules.robots;
        let (or, ar) = (&self.rules.obstacles, &self.rules.arena);
        let obstacle_pos: Vec<Vector2<f64>> = self.obstacles.iter().map(|o| o.position(or, ar)).collect();
        let positions: Vec<(Vector2<f64>, RobotStatus)> = self.robots.iter().map(|r| (r.pos, r.status)).collect();
        for i in 0..self.robots.len() {
            let robot = &self.robots[i];
            if robot.status != RobotStatus::Active || robot.is_turning() {
                continue;
            }
            let (p, fwd) = (robot.pos, robot.direction());
            let in_front = |q: Vector2<f64>, reach: f64| {
                let rel = q - p;
                rel.norm() < reach && rel.dot(&fwd) > 0.0
            };
            let hit_robot = positions.iter().enumerate().any(|(j, (q, s))| j != i && *s == RobotStatus::Active && in_front(*q, 2.0 * rr.radius));
            let hit_obstacle = obstacle_pos.iter().any(|q| in_front(*q, rr.radius + or.body_radius));
            if (hit_robot || hit_obstacle) && self.robots[i].head_touch(rr) {
                self.events.push(GameEvent { t: self.t, kind: GameEventKind::Bump { robot: i } });
            }
        }
    }

    fn drone_contacts(&mut self) {
        let rr = &self.rules.robots;
        let reach = within_reach(&self.rules, self.drone.pos.z);
        for i in 0..self.robots.len() {
            let robot = &self.robots[i];
            if robot.status != RobotStatus::Active || !reach {
                self.latches[i].clear();
                continue;
            }
            let zones = contact_zones(&self.rules, &self.drone.pos, robot.pos, robot.heading(), 0.0);
            for action in self.latches[i].enter(zones) {
                if game_model::apply_action(&mut self.robots[i], rr, action) {
                    let kind = if action == game_model::Action::Top { GameEventKind::TopTouch { robot: i } } else { GameEventKind::HeadTouch { robot: i } };
                    self.events.push(GameEvent { t: self.t, kind });
                }
            }
        }
    }

    fn obstacle_collisions(&mut self) {
        let (or, ar) = (&self.rules.obstacles, &self.rules.arena);
        let d3 = self.drone.pos;
        for k in 0..self.obstacles.len() {
            let p = self.obstacles[k].position(or, ar);
            let gap = (horizontal(&d3) - p).norm() - (or.body_radius + self.rules.drone.radius);
            let hit = gap < 0.0 && d3.z < or.pole_height;
            if d3.z < or.pole_height {
                self.min_clearance = Some(self.min_clearance.map_or(gap, |m| m.min(gap)));
            }
            if hit && !self.obstacle_latch[k] {
                self.collisions += 1;
                self.events.push(GameEvent { t: self.t, kind: GameEventKind::ObstacleCollision { obstacle: k } });
            }
            self.obstacle_latch[k] = hit;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::{wrap_pi, ObstacleRobot, PresetName};
    use std::f64::consts::FRAC_PI_2;
    use nalgebra::Vector3;

    fn hover(t: f64, p: Vector3<f64>) -> TrajectorySetpoint {
        TrajectorySetpoint::hold(t, p)
    }

    #[test]
    fn start_positions() {
        let w = World::new(Rules::iarc(), 1);
        for r in &w.robots {
            let rel = r.pos - Vector2::new(10.0, 10.0);
            assert!((rel.norm() - 1.0).abs() < 1e-12);
            assert!((wrap_pi(rel.y.atan2(rel.x) - r.heading())).abs() < 1e-9, "facing outward");
        }
        assert_eq!(w.obstacles.len(), 4);
    }

    fn one_robot_world(preset: PresetName, heading: f64) -> World {
        one_robot_world_at(preset, heading, Vector2::new(10.0, 10.0))
    }

    fn one_robot_world_at(preset: PresetName, heading: f64, pos: Vector2<f64>) -> World {
        let mut rules = preset.rules();
        rules.robots.noise_max_heading_change = 0.0;
        rules.obstacles.count = 0;
        let r = GroundRobot::natural(0, pos, heading, 5.0, &rules.robots, stream(1, Stream::GroundRobot, 0));
        World::from_parts(rules, 5.0, vec![r], vec![], Drone::landed_at(Vector2::new(2.0, 2.0)))
    }

    #[test]
    fn landing_in_front_fires_one_head_touch() {
        let mut w = one_robot_world(PresetName::Paper, 0.0);
        // land 1 m ahead of the robot
        w.drone = Drone::landed_at(Vector2::new(11.0, 10.0));
        let sp = hover(0.0, Vector3::new(11.0, 10.0, 0.0));
        let mut heads = 0;
        for _ in 0..500 {
            heads += w.step(&sp, 0.02).iter().filter(|e| matches!(e.kind, GameEventKind::HeadTouch { .. })).count();
        }
        assert_eq!(heads, 1, "once per entry");
        assert!(w.robots[0].pos.x < 11.0 - w.rules.head_touch_radius() + 0.02);
        // it reversed and drives away
        assert!(w.robots[0].direction().x < -0.99);
    }

    #[test]
    fn hovering_in_front_does_not_touch() {
        let mut w = one_robot_world(PresetName::Paper, 0.0);
        w.drone.pos = Vector3::new(11.0, 10.0, 1.0);
        let sp = hover(0.0, Vector3::new(11.0, 10.0, 1.0));
        for _ in 0..500 {
            assert!(w.step(&sp, 0.02).iter().all(|e| !matches!(e.kind, GameEventKind::HeadTouch { .. } | GameEventKind::TopTouch { .. })));
        }
    }

    #[test]
    fn coming_down_on_top_fires_one_top_touch_per_entry() {
        let mut w = one_robot_world(PresetName::Iarc, 0.0);
        w.drone.pos = Vector3::new(10.0, 10.0, 0.5);
        let mut tops = 0;
        for k in 0..150 {
            let (p, v) = (w.robots[0].pos, w.robots[0].velocity(&w.rules.robots));
            let z = if k < 100 { 0.0 } else { 1.0 };
            let sp = TrajectorySetpoint { t: 0.0, position: [Some(p.x), Some(p.y), Some(z)], velocity: [Some(v.x), Some(v.y), None], yaw: None };
            tops += w.step(&sp, 0.02).iter().filter(|e| matches!(e.kind, GameEventKind::TopTouch { .. })).count();
        }
        assert_eq!(tops, 1);
        assert!(w.drone.pos.z > w.rules.robots.height + 0.1);
    }

    #[test]
    fn score_counts_herded_and_driven_distance() {
        let mut w = one_robot_world_at(PresetName::Paper, -FRAC_PI_2, Vector2::new(10.0, 4.0));
        let sp = hover(0.0, Vector3::new(2.0, 2.0, 0.0));
        while !w.finished() {
            w.step(&sp, 0.02);
        }
        let s = w.score();
        assert_eq!(s.herded, 1);
        assert!((s.driven_distance - 4.0).abs() < 1e-9);
        assert!(w.t < 5.0 + 4.0 / 0.33 + 0.1, "ends when no robot can move");
    }

    /// A vehicle model the world has never seen: it puts the drone wherever the setpoint
    /// says, at once. The world must fly the drone through it (and judge contacts on where
    /// it put the body), as it will a rigid-body quadrotor.
    #[derive(Clone, Debug)]
    struct Teleport;

    impl VehicleModel for Teleport {
        fn name(&self) -> &'static str {
            "teleport"
        }
        fn step(&mut self, body: &mut Drone, _: &game_model::rules::DroneRules, sp: &TrajectorySetpoint, _: f64, floor: f64) {
            let [x, y, z] = sp.position.map(|c| c.unwrap_or(0.0));
            body.pos = Vector3::new(x, y, z.max(floor));
            body.vel = Vector3::zeros();
        }
        fn boxed_clone(&self) -> Box<dyn VehicleModel> {
            Box::new(self.clone())
        }
    }

    #[test]
    fn the_world_moves_the_drone_through_its_vehicle_model() {
        let rules = PresetName::Paper.rules();
        let w = World::new(rules.clone(), 1);
        assert_eq!(w.vehicle(), "point");
        let target = w.robots[0].pos;
        let mut w = w.with_vehicle(Box::new(Teleport));
        assert_eq!(w.vehicle(), "teleport");
        // One step to a point above robot 0's top plate at touching height: a point
        // vehicle (at most 3 m/s from the ground) could not be there; the teleport is.
        let sp = TrajectorySetpoint::hold(0.0, Vector3::new(target.x, target.y, rules.robots.height + 0.01));
        let events = w.step(&sp, 0.02).to_vec();
        assert!((w.drone.pos.xy() - target).norm() < 0.1 && w.drone.pos.z > rules.robots.height, "{:?}", w.drone.pos);
        assert!(events.iter().any(|e| matches!(e.kind, GameEventKind::TopTouch { robot: 0 })), "the world judged contacts on the model's body: {events:?}");
        let mut copy = w.clone();
        copy.fly_after_game(&sp, 0.02);
        assert_eq!(copy.vehicle(), "teleport", "a cloned world keeps its model");
    }

    #[test]
    fn drone_hitting_a_pole_counts_once() {
        let mut rules = Rules::iarc();
        rules.robots.count = 1;
        let mut w = World::new(rules, 3);
        let p = w.obstacles[0].position(&w.rules.obstacles, &w.rules.arena);
        w.drone.pos = Vector3::new(p.x, p.y, 1.0);
        let sp = hover(0.0, Vector3::new(p.x, p.y, 1.0));
        for _ in 0..10 {
            w.step(&sp, 0.02);
        }
        assert_eq!(w.score().collisions, 1);
    }

    /// Two robots driving at each other: under the firmware's rules their bumpers meet and
    /// both turn around; under the paper's (no bumpers) they drive on.
    #[test]
    fn bumpers_turn_robots_that_meet() {
        for (preset, bumpers) in [(PresetName::Iarc, true), (PresetName::Paper, false)] {
            let mut rules = preset.rules();
            rules.robots.count = 2;
            rules.robots.noise_max_heading_change = 0.0;
            rules.obstacles.count = 0;
            let rr = rules.robots.clone();
            // 3 s into a period: the reversal at 20 s is over.
            let t0 = 23.0;
            let a = GroundRobot::natural(0, Vector2::new(8.0, 10.0), 0.0, t0, &rr, game_model::rng::stream(1, game_model::rng::Stream::GroundRobot, 0));
            let b = GroundRobot::natural(1, Vector2::new(12.0, 10.0), std::f64::consts::PI, t0, &rr, game_model::rng::stream(1, game_model::rng::Stream::GroundRobot, 1));
            let mut w = World::from_parts(rules, t0, vec![a, b], vec![], crate::Drone::landed_at(Vector2::new(2.0, 2.0)));
            let sp = hover(0.0, Vector3::new(2.0, 2.0, 0.0));
            // 2 m each at 0.33 m/s: they meet after about 6 s; 10 s is well before the timer.
            while w.t < t0 + 10.0 {
                w.step(&sp, 0.02);
            }
            let (ha, hb) = (w.robots[0].heading(), w.robots[1].heading());
            let gap = w.robots[1].pos.x - w.robots[0].pos.x;
            if bumpers {
                assert!(gap > 0.0, "{preset}: they passed through each other");
                assert!((ha - std::f64::consts::PI).abs() < 0.05 && hb.abs().min((hb - std::f64::consts::TAU).abs()) < 0.05, "{preset}: headings {ha} {hb}");
            } else {
                assert!(gap < 0.0, "{preset}: without bumpers they drive through each other");
                assert!(ha.abs() < 1e-9 && (hb - std::f64::consts::PI).abs() < 1e-9, "{preset}: headings {ha} {hb}");
            }
        }
    }

    #[test]
    fn overlapping_robots_are_pushed_apart_when_bodies_are_solid() {
        for (preset, solid) in [(PresetName::Iarc, true), (PresetName::Paper, false)] {
            let mut rules = preset.rules();
            rules.robots.count = 2;
            rules.robots.bumper_collisions = false;
            rules.obstacles.count = 0;
            let rr = rules.robots.clone();
            let a = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rr, stream(1, Stream::GroundRobot, 0));
            let b = GroundRobot::natural(1, Vector2::new(10.1, 10.0), std::f64::consts::FRAC_PI_2, 3.0, &rr, stream(1, Stream::GroundRobot, 1));
            let mut w = World::from_parts(rules, 3.0, vec![a, b], vec![], Drone::landed_at(Vector2::new(2.0, 2.0)));
            w.step(&hover(0.0, Vector3::new(2.0, 2.0, 0.0)), 0.02);
            let gap = (w.robots[1].pos - w.robots[0].pos).norm();
            if solid {
                assert!(gap >= 2.0 * rr.radius - 1e-9, "{preset}: still overlapping, {gap} m apart");
            } else {
                assert!(gap < 2.0 * rr.radius, "{preset}: {gap}");
            }
        }
    }

    #[test]
    fn firmware_obstacle_robots_stop_for_a_landed_drone_in_front() {
        for (preset, stops) in [(PresetName::Iarc, true), (PresetName::Paper, false)] {
            let mut rules = preset.rules();
            rules.robots.count = 1;
            rules.obstacles.count = 1;
            let o = ObstacleRobot::start_all(&rules.obstacles);
            let p = o[0].position(&rules.obstacles, &rules.arena);
            let fwd = game_model::obstacle::velocity_at_angle(&rules.obstacles, o[0].angle).normalize();
            let drone_at = p + fwd * (rules.obstacles.body_radius + rules.drone.radius - 0.02);
            let r = GroundRobot::natural(0, Vector2::new(10.0, 10.0), 0.0, 3.0, &rules.robots, stream(1, Stream::GroundRobot, 0));
            let mut w = World::from_parts(rules, 3.0, vec![r], o, Drone::landed_at(drone_at));
            let sp = hover(0.0, Vector3::new(drone_at.x, drone_at.y, 0.0));
            for _ in 0..10 {
                w.step(&sp, 0.02);
            }
            assert_eq!(w.obstacles[0].stopped, stops, "{preset}");
        }
    }
}
