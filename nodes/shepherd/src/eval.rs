//! `shepherd eval BAG`: the game's outcome from a recorded bag's ground truth: score, the
//! time of each herd, the decision timeline, and the action-delay predictor's error against
//! the real delays (decision to accomplished action, from the planner's reports). With a
//! policy, the recorded arena states are replayed through a decider core offline and its
//! choices are compared with the recorded ones. A damaged bag is evaluated as far as it can
//! be read; the damage (file and byte offset) is reported.

use anyhow::{bail, Result};
use serde::Serialize;
use std::path::Path;

use game_model::Action;
use node_runtime::raw::decode_exact;
use node_runtime::topics::{self, TopicDef};
use node_runtime::convert;
use rosbag::{BagContents, StoredMessage};
use shepherd_msgs::shepherd_msgs::msg as sm;

use crate::closed_loop::Trace;
use crate::launch::SavedLaunch;
use crate::node_params::{decider_stepper, estimator_stepper, DeciderParams, EstimatorNodeParams};

/// One decision with a target, and what became of it.
#[derive(Clone, Debug, Serialize)]
pub struct TimelineEntry {
    /// Decision time, s.
    pub t: f64,
    pub target: u8,
    /// `head` or `top`.
    pub action: String,
    pub predicted_delay_s: f64,
    pub expected_reward: f64,
    /// The planner's outcome (`accomplished`, `target_gone`, ...), if it reported one.
    pub outcome: Option<String>,
    /// Game time of the outcome, s.
    pub end_t: Option<f64>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Evaluation {
    pub herded: u8,
    pub driven_distance_m: f64,
    pub lost: u8,
    pub stalled: u8,
    pub collisions: u32,
    pub sim_time_s: f64,
    /// Final true state of every robot: x, y, heading, status code.
    pub final_robots: Vec<[f64; 4]>,
    /// (robot id, game time it crossed the green edge).
    pub herd_times: Vec<(u8, f64)>,
    /// Decisions with a target.
    pub decisions: usize,
    pub timeline: Vec<TimelineEntry>,
    /// Real minus predicted action delay over accomplished actions, s (negative: early, as eq. 25 wants).
    pub delay_error_mean_s: Option<f64>,
    pub delay_error_max_s: Option<f64>,
    /// Median and 95th percentile of real minus predicted delay, s.
    pub delay_error_p50_s: Option<f64>,
    pub delay_error_p95_s: Option<f64>,
    pub messages: usize,
    /// Where the bag is damaged (file, byte offset, what); what could be read was evaluated.
    pub damage: Vec<String>,
}

/// The message if it was recorded on `topic` and decodes as that topic's type.
fn on<M: serde::de::DeserializeOwned>(m: &StoredMessage, topic: &TopicDef<M>) -> Option<M> {
    let data = &m.data;
    (m.topic == topic.name && data.len() >= 4 && data[..2] == [0, 1]).then(|| decode_exact::<M>(&data[4..])).flatten()
}

fn action_name(code: u8) -> String {
    match Action::from_index(code) {
        Some(Action::Head) => "head".into(),
        Some(Action::Top) => "top".into(),
        Some(Action::None) => "none".into(),
        None => format!("code {code}"),
    }
}

fn outcome_name(code: u8) -> String {
    match code {
        sm::PlannerStatus::OUTCOME_ACCOMPLISHED => "accomplished".into(),
        sm::PlannerStatus::OUTCOME_TARGET_GONE => "target_gone".into(),
        sm::PlannerStatus::OUTCOME_TIMEOUT => "timeout".into(),
        sm::PlannerStatus::OUTCOME_OBSTACLE_TOO_CLOSE => "obstacle_too_close".into(),
        sm::PlannerStatus::OUTCOME_SUPERSEDED => "superseded".into(),
        c => format!("code {c}"),
    }
}

/// Reads a bag; a file that is not MCAP at all is an error, any other damage is reported.
pub fn read(bag: &Path) -> Result<BagContents> {
    Ok(rosbag::read_bag(bag)?)
}

pub fn evaluate(bag: &Path) -> Result<Evaluation> {
    evaluate_contents(&read(bag)?, bag)
}

pub fn evaluate_contents(contents: &BagContents, bag: &Path) -> Result<Evaluation> {
    let messages = &contents.messages;
    let mut score: Option<sm::GameScore> = None;
    let mut truth: Option<sm::ArenaState> = None;
    let mut herd_times: Vec<(u8, f64)> = Vec::new();
    let mut timeline: Vec<TimelineEntry> = Vec::new();
    let mut open: std::collections::BTreeMap<i64, usize> = Default::default();
    let mut errors = Vec::new();
    for m in messages {
        if let Some(s) = on(m, &topics::SCORE) {
            score = Some(s);
        } else if let Some(t) = on(m, &topics::GROUND_TRUTH) {
            let at = convert::seconds(&t.header.stamp);
            for r in &t.robots {
                if r.status == sm::RobotState::STATUS_HERDED && !herd_times.iter().any(|(id, _)| *id == r.id) {
                    herd_times.push((r.id, at));
                }
            }
            truth = Some(t);
        } else if let Some(d) = on(m, &topics::DECISION) {
            if d.has_target && timeline.last().is_none_or(|l: &TimelineEntry| convert::time_of(l.t) != d.header.stamp) {
                open.insert(d.header.stamp.to_nanos(), timeline.len());
                timeline.push(TimelineEntry {
                    t: convert::seconds(&d.header.stamp),
                    target: d.target,
                    action: action_name(d.action),
                    predicted_delay_s: d.predicted_delay,
                    expected_reward: d.expected_reward,
                    outcome: None,
                    end_t: None,
                });
            }
        } else if let Some(s) = on(m, &topics::PLANNER_STATUS) {
            if s.outcome == sm::PlannerStatus::OUTCOME_IN_PROGRESS {
                continue;
            }
            if let Some(k) = open.remove(&s.decision_stamp.to_nanos()) {
                let e = &mut timeline[k];
                let end = convert::seconds(&s.header.stamp);
                e.outcome = Some(outcome_name(s.outcome));
                e.end_t = Some(end);
                if s.outcome == sm::PlannerStatus::OUTCOME_ACCOMPLISHED {
                    errors.push(end - e.t - e.predicted_delay_s);
                }
            }
        }
    }
    let damage: Vec<String> = contents.damage.iter().map(|d| d.to_string()).collect();
    let Some(score) = score else {
        bail!("{}: no /sim/score in the bag ({} messages read{})", bag.display(), messages.len(), damage.first().map(|d| format!("; {d}")).unwrap_or_default());
    };
    Ok(Evaluation {
        herded: score.herded,
        driven_distance_m: score.driven_distance,
        lost: score.lost,
        stalled: score.stalled,
        collisions: score.collisions,
        sim_time_s: convert::seconds(&score.header.stamp),
        final_robots: truth.map(|t| t.robots.iter().map(|r| [r.x, r.y, r.heading, f64::from(r.status)]).collect()).unwrap_or_default(),
        herd_times,
        decisions: timeline.len(),
        timeline,
        delay_error_mean_s: (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64),
        delay_error_max_s: errors.iter().copied().reduce(f64::max),
        delay_error_p50_s: quantile(&errors, 0.5),
        delay_error_p95_s: quantile(&errors, 0.95),
        messages: messages.len(),
        damage,
    })
}

/// The q-quantile (nearest rank) of `v`.
fn quantile(v: &[f64], q: f64) -> Option<f64> {
    let mut s: Vec<f64> = v.iter().copied().filter(|x| x.is_finite()).collect();
    if s.is_empty() {
        return None;
    }
    s.sort_by(f64::total_cmp);
    let k = ((q * s.len() as f64).ceil() as usize).clamp(1, s.len()) - 1;
    Some(s[k])
}

/// The nodes' parameters for an offline replay: from the bag's `launch.json` when it has
/// one, else the nodes' defaults.
pub fn recorded_parameters(bag: &Path) -> Result<(EstimatorNodeParams, DeciderParams)> {
    let dir = if bag.is_file() { bag.parent().unwrap_or(Path::new(".")) } else { bag };
    match SavedLaunch::load(dir)? {
        Some(l) => Ok((l.parameters(dir, "arena_estimator")?.unwrap_or_default(), l.parameters(dir, "lut_decider")?.unwrap_or_default())),
        None => {
            log::warn!("{} has no {}: using the nodes' default parameters", dir.display(), crate::launch::SAVED_LAUNCH);
            Ok(Default::default())
        }
    }
}


/// Replays the bag's recorded inputs (detections, drone odometry, planner reports) through
/// the estimator and decider cores with the nodes' lockstep sequencing, in the order the
/// recorder received them; returns the decision messages the decider node would publish.
pub fn replay_decisions(contents: &BagContents, est: &EstimatorNodeParams, dec: &DeciderParams) -> Result<Vec<sm::Decision>> {
    let mut estimator = estimator_stepper(est)?;
    let (name, mut decider) = decider_stepper(dec)?;
    let mut out = Vec::new();
    for m in &contents.messages {
        if let Some(d) = on(m, &topics::DETECTIONS) {
            estimator.detections(&d);
        } else if let Some(o) = on(m, &topics::DRONE_ODOM) {
            estimator.odometry(&o);
        } else if let Some(s) = on(m, &topics::PLANNER_STATUS) {
            estimator.status(&s);
            decider.status(&s);
        } else {
            continue;
        }
        for a in estimator.ready() {
            decider.state(&convert::arena_msg(&a));
        }
        out.extend(decider.ready().iter().map(|d| convert::decision_msg(d, name.as_str())));
    }
    Ok(out)
}

/// The bag's recorded decision messages, in order.
/// A decision re-sent for the same step (the decider answers a re-sent step again) counts once.
pub fn recorded_decisions(contents: &BagContents) -> Vec<sm::Decision> {
    let mut out: Vec<sm::Decision> = Vec::new();
    for d in contents.messages.iter().filter_map(|m| on(m, &topics::DECISION)) {
        if out.last().is_some_and(|l| l.header.stamp == d.header.stamp) {
            continue;
        }
        out.push(d);
    }
    out
}

/// Where an offline policy chose otherwise than the recorded one.
#[derive(Clone, Debug, Serialize)]
pub struct DecisionDiff {
    pub t: f64,
    /// (target or null, action, expected reward).
    pub recorded: (Option<u8>, String, f64),
    pub offline: (Option<u8>, String, f64),
}

#[derive(Clone, Debug, Serialize)]
pub struct PolicyComparison {
    pub recorded_policy: String,
    pub policy: String,
    /// Recorded arena states the policy was asked about (the steps the planner was idle).
    pub compared: usize,
    pub same: usize,
    pub differ: Vec<DecisionDiff>,
    /// Mean expected reward of the recorded choices and of the offline ones, over the
    /// decisions with a target.
    pub recorded_reward_mean: Option<f64>,
    pub offline_reward_mean: Option<f64>,
}

/// Replays the recorded arena states (`/arena/state`) and planner reports through a decider
/// core running `dec` offline; compares its choices with the recorded decisions step by step.
pub fn compare_policy(contents: &BagContents, dec: &DeciderParams) -> Result<PolicyComparison> {
    let (name, mut decider) = decider_stepper(dec)?;
    let mut offline = Vec::new();
    for m in &contents.messages {
        if let Some(s) = on(m, &topics::ARENA_STATE) {
            decider.state(&s);
        } else if let Some(s) = on(m, &topics::PLANNER_STATUS) {
            decider.status(&s);
        } else {
            continue;
        }
        offline.extend(decider.ready());
    }
    let recorded = recorded_decisions(contents);
    let by_stamp: std::collections::BTreeMap<i64, &sm::Decision> = recorded.iter().map(|d| (d.header.stamp.to_nanos(), d)).collect();
    let (mut compared, mut same, mut differ) = (0, 0, Vec::new());
    let (mut rec_rewards, mut off_rewards) = (Vec::new(), Vec::new());
    for d in &offline {
        let Some(r) = by_stamp.get(&game_model::time::to_nanos(d.t)) else { continue };
        compared += 1;
        let rec_target = r.has_target.then_some(r.target);
        let off_target = d.target.map(|t| t as u8);
        if r.has_target {
            rec_rewards.push(r.expected_reward);
        }
        if d.target.is_some() {
            off_rewards.push(d.expected_reward);
        }
        if rec_target == off_target && (rec_target.is_none() || r.action == d.action.index() as u8) {
            same += 1;
        } else {
            differ.push(DecisionDiff {
                t: d.t,
                recorded: (rec_target, action_name(r.action), r.expected_reward),
                offline: (off_target, action_name(d.action.index() as u8), d.expected_reward),
            });
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Ok(PolicyComparison {
        recorded_policy: recorded.first().map(|d| d.policy.clone()).unwrap_or_default(),
        policy: name.as_str().to_string(),
        compared,
        same,
        differ,
        recorded_reward_mean: mean(&rec_rewards),
        offline_reward_mean: mean(&off_rewards),
    })
}

/// Draws `DIR/trajectories.{png,svg}` (robots' true paths and the drone's, with the
/// accomplished actions) and `DIR/timeline.{png,svg}` from a bag.
pub fn plot(contents: &BagContents, e: &Evaluation, dir: &Path, title: &str) -> Result<()> {
    let mut trace = Trace { interval: 0.5, ..Default::default() };
    let mut next = 0.0;
    let mut size = 20.0f64;
    for m in &contents.messages {
        let Some(t) = on(m, &topics::GROUND_TRUTH) else { continue };
        let at = convert::seconds(&t.header.stamp);
        if at + 1e-9 < next {
            continue;
        }
        next = at + trace.interval;
        for r in &t.robots {
            let k = r.id as usize;
            if trace.robots.len() <= k {
                trace.robots.resize(k + 1, Vec::new());
            }
            trace.robots[k].push([r.x, r.y]);
            size = size.max(r.x).max(r.y);
        }
        trace.drone.push([t.drone_position.x, t.drone_position.y, t.drone_position.z]);
    }
    for entry in e.timeline.iter().filter(|x| x.outcome.as_deref() == Some("accomplished")) {
        let action = if entry.action == "head" { Action::Head } else { Action::Top };
        trace.actions.push(crate::closed_loop::ActionRecord {
            decision: game_model::interfaces::Decision { t: entry.t, target: Some(u32::from(entry.target)), action, predicted_delay: entry.predicted_delay_s, expected_reward: entry.expected_reward },
            outcome: game_model::interfaces::ActionOutcome::Accomplished,
            end_t: entry.end_t.unwrap_or(entry.t),
            phase_durations: [0.0; 3],
        });
    }
    let size = if size <= 20.0 { 20.0 } else { size.ceil() };
    crate::plot::trajectories(dir, "trajectories", &trace, size, title)?;
    let bars: Vec<crate::plot::TimelineBar> = e
        .timeline
        .iter()
        .map(|x| crate::plot::TimelineBar { target: x.target, start: x.t, end: x.end_t.unwrap_or(e.sim_time_s), action: if x.action == "head" { Action::Head } else { Action::Top }, accomplished: x.outcome.as_deref() == Some("accomplished") })
        .collect();
    crate::plot::timeline(dir, "timeline", &bars, &e.herd_times, e.sim_time_s.max(1.0), trace.robots.len().max(1), &format!("decisions: {title}"))
}
