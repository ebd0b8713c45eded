//! Ideal execution, the paper's own evaluation loop (Sec. VII; Alg. 1 lines 4-5): the policy
//! decides on the true state, the chosen action takes effect on the true state exactly at
//! t + t_a-hat (its predicted action delay), and the drone is then at the target. No sensor,
//! estimator, planner or flight; the robots, obstacle robots and their rules are the
//! plant's own. A policy that waits is asked again `wait_s` later.

use nalgebra::{Vector2, Vector3};

use game_model::interfaces::ActionOutcome;
use game_model::{Action, RobotStatus, TrajectorySetpoint};
use pipeline::decider::PolicySpec;
use sim_plant::World;

use crate::actions::ActionRecord;
use crate::game::{EpisodeResult, LoopConfig, Trace};

/// Runs one game of ideal execution.
pub fn run_ideal_episode(cfg: &LoopConfig, seed: u64, spec: &PolicySpec, mut trace: Option<&mut Trace>) -> EpisodeResult {
    let rules = &cfg.rules;
    let mut world = World::new(rules.clone(), seed);
    // The world's own drone is kept out of the game, above every robot and pole.
    let parked = Vector3::new(rules.drone.start[0], rules.drone.start[1], rules.obstacles.pole_height.max(rules.robots.height) + 1.0);
    world.drone.pos = parked;
    world.drone.vel = Vector3::zeros();
    let hold = TrajectorySetpoint::hold(0.0, parked);
    let mut drone = Vector2::new(rules.drone.start[0], rules.drone.start[1]);
    let mut policy = spec.instantiate(rules, seed);
    let dt = cfg.planner.dt();
    let trace_every = (0.5 / dt).round().max(1.0) as u64;
    if let Some(tr) = trace.as_deref_mut() {
        tr.interval = trace_every as f64 * dt;
        tr.robots = vec![Vec::new(); world.robots.len()];
    }
    let mut step: u64 = 0;
    let mut advance = |world: &mut World, until: f64, drone: Vector2<f64>, trace: &mut Option<&mut Trace>| {
        while world.t < until - 1e-9 && !world.finished() {
            world.step(&hold, dt);
            step += 1;
            if let Some(tr) = trace.as_deref_mut() {
                if step.is_multiple_of(trace_every) {
                    for (path, r) in tr.robots.iter_mut().zip(&world.robots) {
                        path.push([r.pos.x, r.pos.y]);
                    }
                    tr.drone.push([drone.x, drone.y, 0.0]);
                }
            }
        }
    };
    let (mut decisions, mut accomplished, mut failed, mut head, mut top) = (0u32, 0u32, 0u32, 0u32, 0u32);
    let mut records = Vec::new();
    while !world.finished() {
        let mut arena = world.truth();
        arena.drone.pos = Vector3::new(drone.x, drone.y, 0.0);
        arena.drone.vel = Vector3::zeros();
        decisions += 1;
        let d = policy.decide(&arena);
        let target = d.target.filter(|_| d.action != Action::None);
        let Some(id) = target else {
            let until = world.t + cfg.wait_s;
            advance(&mut world, until, drone, &mut trace);
            continue;
        };
        // At least one step, so that a zero delay cannot stall the game.
        let until = world.t + d.predicted_delay.max(dt);
        advance(&mut world, until, drone, &mut trace);
        if world.finished() {
            break;
        }
        let i = id as usize;
        let took = world.robots.get(i).is_some_and(|r| r.status == RobotStatus::Active) && world.act(i, d.action);
        if took {
            accomplished += 1;
            match d.action {
                Action::Head => head += 1,
                Action::Top => top += 1,
                Action::None => {}
            }
        } else {
            failed += 1;
        }
        let outcome = if took { ActionOutcome::Accomplished } else { ActionOutcome::TargetGone };
        records.push(ActionRecord { decision: d, outcome, end_t: world.t, phase_durations: [0.0; 3] });
        if let Some(r) = world.robots.get(i) {
            drone = r.pos;
        }
    }
    if let Some(tr) = trace {
        tr.events = world.events().to_vec();
        tr.actions = records;
    }
    EpisodeResult {
        seed,
        score: world.score(),
        sim_time: world.t,
        decisions,
        accomplished,
        failed,
        head_actions: head,
        top_actions: top,
        final_robots: world.robots.iter().map(|r| [r.pos.x, r.pos.y, r.heading(), f64::from(r.status.code())]).collect(),
    }
}
