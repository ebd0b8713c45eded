//! Ideal execution, the paper's own evaluation loop (Sec. VII; Alg. 1 lines 4-5): the policy
//! decides on the true state, the chosen action takes effect on the true state exactly at
//! t + t_a-hat (its predicted action delay), and the drone is then at the target. No sensor,
//! estimator, planner or flight; the robots, obstacle robots and their rules are the
//! plant's own. A policy that waits is asked again `wait_s` later. The DQN trainer steps
//! the same game (`IdealGame`).

use nalgebra::{Vector2, Vector3};

use game_model::interfaces::{ActionOutcome, ArenaEstimate, Decision};
use game_model::{Action, RobotStatus, TrajectorySetpoint};
use pipeline::decider::PolicySpec;
use sim_plant::World;

use crate::actions::{ActionRecord, ActionStats};
use crate::game::{EpisodeResult, EstimateStats, LoopConfig, Trace};

/// A game in ideal execution, one decision at a time.
pub struct IdealGame {
    pub world: World,
    /// Where the drone is (the last target's position at its action).
    pub drone: Vector2<f64>,
    hold: TrajectorySetpoint,
    dt: f64,
    wait_s: f64,
    trace_every: u64,
    step: u64,
    pub records: Vec<ActionRecord>,
}

impl IdealGame {
    pub fn new(cfg: &LoopConfig, seed: u64) -> IdealGame {
        let rules = &cfg.rules;
        let mut world = World::new(rules.clone(), seed);
        // The world's own drone is kept out of the game, above every robot and pole.
        let parked = Vector3::new(rules.drone.start[0], rules.drone.start[1], rules.obstacles.pole_height.max(rules.robots.height) + 1.0);
        world.drone.pos = parked;
        world.drone.vel = Vector3::zeros();
        let dt = cfg.control().dt();
        IdealGame {
            world,
            drone: Vector2::new(rules.drone.start[0], rules.drone.start[1]),
            hold: TrajectorySetpoint::hold(0.0, parked),
            dt,
            wait_s: cfg.nodes.decider.wait_s,
            trace_every: (0.5 / dt).round().max(1.0) as u64,
            step: 0,
            records: Vec::new(),
        }
    }

    pub fn finished(&self) -> bool {
        self.world.finished()
    }

    /// The true state, with the drone where ideal execution puts it.
    pub fn arena(&self) -> ArenaEstimate {
        let mut arena = self.world.truth();
        arena.drone.pos = Vector3::new(self.drone.x, self.drone.y, 0.0);
        arena.drone.vel = Vector3::zeros();
        arena
    }

    fn advance(&mut self, until: f64, trace: &mut Option<&mut Trace>) {
        while self.world.t < until - 1e-9 && !self.world.finished() {
            self.world.step(&self.hold, self.dt);
            self.step += 1;
            if let Some(tr) = trace.as_deref_mut() {
                if self.step.is_multiple_of(self.trace_every) {
                    for (path, r) in tr.robots.iter_mut().zip(&self.world.robots) {
                        path.push([r.pos.x, r.pos.y]);
                    }
                    tr.drone.push([self.drone.x, self.drone.y, 0.0]);
                }
            }
        }
    }

    /// Carries `d` out: waits `wait_s`, or acts on its target after its predicted delay
    /// (at least one step, so that a zero delay cannot stall the game). Returns whether an
    /// action took effect.
    pub fn execute(&mut self, d: &Decision, mut trace: Option<&mut Trace>) -> bool {
        let Some(i) = d.target.filter(|_| d.action != Action::None).map(|t| t as usize) else {
            let until = self.world.t + self.wait_s;
            self.advance(until, &mut trace);
            return false;
        };
        let until = self.world.t + d.predicted_delay.max(self.dt);
        self.advance(until, &mut trace);
        if self.world.finished() {
            return false;
        }
        let took = self.world.robots.get(i).is_some_and(|r| r.status == RobotStatus::Active) && self.world.act(i, d.action);
        let outcome = if took { ActionOutcome::Accomplished } else { ActionOutcome::TargetGone };
        self.records.push(ActionRecord { decision: *d, outcome, end_t: self.world.t, phase_durations: [0.0; 3], hold_s: 0.0 });
        if let Some(r) = self.world.robots.get(i) {
            self.drone = r.pos;
        }
        took
    }

    /// The episode's result so far.
    pub fn result(&self, seed: u64, decisions: u32) -> EpisodeResult {
        let (mut accomplished, mut failed, mut head, mut top) = (0u32, 0u32, 0u32, 0u32);
        for r in &self.records {
            if r.outcome == ActionOutcome::Accomplished {
                accomplished += 1;
                match r.decision.action {
                    Action::Head => head += 1,
                    Action::Top => top += 1,
                    Action::None => {}
                }
            } else {
                failed += 1;
            }
        }
        let world = &self.world;
        EpisodeResult {
            seed,
            score: world.score(),
            sim_time: world.t,
            decisions,
            accomplished,
            failed,
            head_actions: head,
            top_actions: top,
            estimate_stats: EstimateStats::default(),
            // The true state: nothing is tracked.
            tracking: crate::tracking::TrackerMetrics::default(),
            action_stats: ActionStats::of(&self.records, |robot, action, from, to| crate::game::true_contact(world.events(), robot, action, from, to)),
            final_robots: world.robots.iter().map(|r| [r.pos.x, r.pos.y, r.heading(), f64::from(r.status.code())]).collect(),
        }
    }
}

/// Runs one game of ideal execution.
pub fn run_ideal_episode(cfg: &LoopConfig, seed: u64, spec: &PolicySpec, mut trace: Option<&mut Trace>) -> EpisodeResult {
    let mut game = IdealGame::new(cfg, seed);
    let mut policy = spec.instantiate(&cfg.rules, seed);
    if let Some(tr) = trace.as_deref_mut() {
        tr.interval = game.trace_every as f64 * game.dt;
        tr.robots = vec![Vec::new(); game.world.robots.len()];
    }
    let mut decisions = 0u32;
    while !game.finished() {
        decisions += 1;
        let d = policy.decide(&game.arena());
        game.execute(&d, trace.as_deref_mut());
    }
    let result = game.result(seed, decisions);
    if let Some(tr) = trace {
        tr.events = game.world.events().to_vec();
        tr.actions = std::mem::take(&mut game.records);
    }
    result
}
