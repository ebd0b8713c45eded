//! Offline evaluation of a recorded game (`shepherd eval BAG`): the outcome from a bag's ground truth: score, the
//! time of each herd, the decision timeline, and the action-delay predictor's error against
//! the real delays (decision to accomplished action, from the planner's reports). With a
//! policy, the recorded arena states are replayed through a decider stepper offline and its
//! choices are compared with the recorded ones; with `--reproduce`, the recorded inputs go
//! through the estimator and decider steppers (the nodes' own code) and must give exactly
//! the recorded decisions. A damaged bag is evaluated as far as it can be read; the damage
//! (file and byte offset) is reported.

use anyhow::{bail, Context, Result};
use serde::Serialize;
use std::path::Path;

use game_model::interfaces::ActionOutcome;
use game_model::Action;
use policies::PolicyName;
use node_runtime::raw::decode_serialized;
use node_runtime::TopicDef;
use pipeline::decider::{DeciderOutput, DeciderNodeParams, DeciderStepper};
use pipeline::estimator::{EstimatorNodeParams, EstimatorOutput, EstimatorStepper};
use pipeline::{convert, topics};
use rosbag::{BagContents, StoredMessage};
use shepherd_msgs::shepherd_msgs::msg as sm;
use crate::actions::{ActionLog, ActionRecord};
use crate::plot::{self, TimelineBar};
use crate::Trace;
use launcher::saved::{SavedLaunch, SAVED_LAUNCH};

/// One decision with a target, and what became of it.
#[derive(Clone, Debug, Serialize)]
pub struct TimelineEntry {
    /// Decision time, s.
    pub t: f64,
    pub target: u32,
    pub action: Action,
    pub predicted_delay_s: f64,
    pub expected_reward: f64,
    /// The planner's outcome, if it reported one.
    pub outcome: Option<ActionOutcome>,
    /// Game time of the outcome, s.
    pub end_t: Option<f64>,
}

impl From<&ActionRecord> for TimelineEntry {
    fn from(r: &ActionRecord) -> Self {
        let d = &r.decision;
        TimelineEntry {
            t: d.t,
            target: d.target.unwrap_or(0),
            action: d.action,
            predicted_delay_s: d.predicted_delay,
            expected_reward: d.expected_reward,
            outcome: r.ended().then_some(r.outcome),
            end_t: r.ended().then_some(r.end_t),
        }
    }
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
    /// The estimator's tracks (/arena/state) against the robots in the arena
    /// (/sim/ground_truth) at the sensor steps (the detection frames' stamps) both carry;
    /// none without either.
    pub tracking: Option<crate::tracking::TrackerMetrics>,
}

/// The message if it was recorded on `topic` and decodes as that topic's type.
pub(crate) fn on<M: serde::de::DeserializeOwned>(m: &StoredMessage, topic: &TopicDef<M>) -> Option<M> {
    (m.topic == topic.resolved("/")).then(|| decode_serialized::<M>(&m.data)).flatten()
}

/// The actions of the recorded game, from its decisions and planner reports.
pub(crate) fn actions(contents: &BagContents) -> Vec<ActionRecord> {
    let mut log = ActionLog::default();
    for m in &contents.messages {
        if let Some(d) = on(m, &topics::DECISION) {
            log.decision(&d);
        } else if let Some(s) = on(m, &topics::PLANNER_STATUS) {
            log.status(&s);
        }
    }
    log.records()
}

/// How many of the messages on `topic` do not decode as its type, and how many there are.
fn undecodable<M: serde::de::DeserializeOwned>(contents: &BagContents, topic: &TopicDef<M>) -> (String, usize, usize) {
    let name = topic.resolved("/");
    let on_topic: Vec<&StoredMessage> = contents.messages.iter().filter(|m| m.topic == name).collect();
    let bad = on_topic.iter().filter(|m| decode_serialized::<M>(&m.data).is_none()).count();
    (name, bad, on_topic.len())
}

pub fn evaluate(contents: &BagContents, bag: &Path) -> Result<Evaluation> {
    // A game topic whose messages do not decode (other message definitions, a damaged
    // recording) is an error, not "0 decisions" and empty plots.
    let checks = [
        undecodable(contents, &topics::GROUND_TRUTH),
        undecodable(contents, &topics::SCORE),
        undecodable(contents, &topics::DECISION),
        undecodable(contents, &topics::PLANNER_STATUS),
        undecodable(contents, &topics::ARENA_STATE),
        undecodable(contents, &topics::DETECTIONS),
    ];
    for (name, bad, total) in &checks {
        if *bad > 0 && bad == total {
            bail!("{}: none of the {total} messages on {name} decodes as its message type (recorded with other message definitions, or damaged); the game cannot be evaluated from them", bag.display());
        }
        if *bad > 0 {
            eprintln!("warning: {}: {bad} of the {total} messages on {name} do not decode as its message type; evaluating without them", bag.display());
        }
    }
    let messages = &contents.messages;
    let mut score: Option<sm::GameScore> = None;
    let mut truth: Option<sm::ArenaState> = None;
    let mut herd_times: Vec<(u8, f64)> = Vec::new();
    // Ground truth by stamp, scored against the estimate of the same stamp (which the
    // recorder may have stored before or after it).
    let mut truths: std::collections::BTreeMap<i64, sm::ArenaState> = std::collections::BTreeMap::new();
    let mut states: std::collections::BTreeMap<i64, sm::ArenaState> = std::collections::BTreeMap::new();
    let mut frames: std::collections::BTreeSet<i64> = std::collections::BTreeSet::new();
    for m in messages {
        if let Some(s) = on(m, &topics::ARENA_STATE) {
            states.insert(s.header.stamp.to_nanos(), s);
            continue;
        }
        if let Some(d) = on(m, &topics::DETECTIONS) {
            frames.insert(d.header.stamp.to_nanos());
            continue;
        }
        if let Some(s) = on(m, &topics::SCORE) {
            score = Some(s);
        } else if let Some(t) = on(m, &topics::GROUND_TRUTH) {
            let at = convert::seconds(&t.header.stamp);
            for r in &t.robots {
                if r.status == sm::RobotState::STATUS_HERDED && !herd_times.iter().any(|(id, _)| *id == r.id) {
                    herd_times.push((r.id, at));
                }
            }
            truths.insert(t.header.stamp.to_nanos(), t.clone());
            truth = Some(t);
        }
    }
    let mut scorer = crate::tracking::TrackScorer::new(crate::tracking::MATCH_THRESHOLD_M);
    let mut scored = false;
    // At the sensor steps (the stamps of the detection frames, as the in-process game
    // scores them), or at every stamp when the bag has no detections.
    for (stamp, t) in truths.iter().filter(|(s, _)| frames.is_empty() || frames.contains(s)) {
        if let Some(s) = states.get(stamp) {
            scorer.frame_msgs(t, s);
            scored = true;
        }
    }
    let records = actions(contents);
    let errors: Vec<f64> = records.iter().filter(|r| r.outcome == ActionOutcome::Accomplished).map(|r| r.end_t - r.decision.t - r.decision.predicted_delay).collect();
    let damage: Vec<String> = contents.damage.iter().map(|d| d.to_string()).collect();
    let Some(score) = score else {
        bail!("{}: no /sim/score in the bag ({} messages read{})", bag.display(), messages.len(), damage.first().map(|d| format!("; {d}")).unwrap_or_default());
    };
    let timeline: Vec<TimelineEntry> = records.iter().map(TimelineEntry::from).collect();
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
        tracking: scored.then(|| scorer.finish()),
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
/// one, else the nodes' defaults; the decider gets the asset file its policy needs.
/// `rules`, when given, replaces the recorded nodes' rules (a rules file and single rules
/// added to the recorded ones); the decider's asset files are then made for the new rules.
pub fn recorded_parameters(bag: &Path, rules: Option<(Option<&Path>, &[String])>) -> Result<(EstimatorNodeParams, DeciderNodeParams)> {
    let dir = if bag.is_file() { bag.parent().unwrap_or(Path::new(".")) } else { bag };
    let (mut est, mut dec): (EstimatorNodeParams, DeciderNodeParams) = match SavedLaunch::load(dir)? {
        Some(l) => (recorded(&l, dir, "arena_estimator")?.unwrap_or_default(), recorded(&l, dir, "decider")?.or(recorded(&l, dir, "lut_decider")?).unwrap_or_default()),
        None => {
            log::warn!("{} has no {SAVED_LAUNCH}: using the nodes' default parameters", dir.display());
            Default::default()
        }
    };
    if let Some((file, sets)) = rules {
        if let Some(f) = file {
            est.game.rules_file = f.display().to_string();
            dec.game.rules_file = est.game.rules_file.clone();
        }
        est.game.rules_set.extend(sets.iter().cloned());
        dec.game.rules_set.extend(sets.iter().cloned());
        dec.lut_file.clear();
        dec.delay_file.clear();
    }
    // The plant and the planner the game was played with, where the bag has them.
    let peers = match SavedLaunch::load(dir)? {
        Some(l) => crate::assets::DeciderPeers { plant: recorded(&l, dir, "sim_plant")?, planner: recorded(&l, dir, "trajectory_planner")? },
        None => crate::assets::DeciderPeers::default(),
    };
    crate::assets::provide_decider_assets(&mut dec, &peers)?;
    Ok((est, dec))
}

/// The rules the bag's estimator played by, by its launch record; `None` for a bag without one.
pub fn recorded_rules(bag: &Path) -> Result<Option<game_model::Rules>> {
    let dir = if bag.is_file() { bag.parent().unwrap_or(Path::new(".")) } else { bag };
    let Some(l) = SavedLaunch::load(dir)? else { return Ok(None) };
    let Some(est) = recorded::<EstimatorNodeParams>(&l, dir, "arena_estimator")? else { return Ok(None) };
    use pipeline::rules::GameRules;
    Ok(Some(est.rules().with_context(|| format!("the rules {} records", dir.join(SAVED_LAUNCH).display()))?))
}

/// The parameters the node running `exec` resolved at start, by the bag's launch record.
fn recorded<P: node_runtime::NodeParameters>(l: &SavedLaunch, bag_dir: &Path, exec: &str) -> Result<Option<P>> {
    l.node(bag_dir, exec).map(|n| node_runtime::params::of_command_line(&n.ros_args, &n.name, &n.namespace).with_context(|| format!("{exec} in {}", bag_dir.join(SAVED_LAUNCH).display()))).transpose()
}

/// Decision messages with a re-sent one (the same step answered again) counted once.
fn once_per_step(decisions: impl IntoIterator<Item = sm::Decision>) -> Vec<sm::Decision> {
    let mut out: Vec<sm::Decision> = Vec::new();
    for d in decisions {
        if out.last().is_some_and(|l| l.header.stamp == d.header.stamp) {
            continue;
        }
        out.push(d);
    }
    out
}

/// Replays the bag's recorded inputs (detections, drone odometry, planner reports) through
/// the estimator and decider steppers, in the order the recorder received them; returns the
/// decision messages the decider node publishes (a re-sent one counted once).
pub fn replay_decisions(contents: &BagContents, est: &EstimatorNodeParams, dec: &DeciderNodeParams) -> Result<Vec<sm::Decision>> {
    let mut estimator = EstimatorStepper::from_params(&EstimatorNodeParams { markers_period_s: 0.0, ..est.clone() })?;
    let mut decider = DeciderStepper::from_params(dec)?;
    let mut est_out = EstimatorOutput::default();
    let mut dec_out = DeciderOutput::default();
    for m in &contents.messages {
        if let Some(d) = on(m, &topics::DETECTIONS) {
            estimator.detections(&d, &mut est_out);
        } else if let Some(o) = on(m, &topics::DRONE_ODOM) {
            estimator.odometry(&o, &mut est_out);
        } else if let Some(s) = on(m, &topics::PLANNER_STATUS) {
            decider.status(&s, &mut dec_out);
            estimator.status(&s, &mut est_out);
        }
        for s in est_out.states.drain(..) {
            decider.state(&s, &mut dec_out);
        }
    }
    Ok(once_per_step(dec_out.decisions))
}

/// The bag's recorded decision messages, in order (a re-sent one counted once).
pub fn recorded_decisions(contents: &BagContents) -> Vec<sm::Decision> {
    once_per_step(contents.messages.iter().filter_map(|m| on(m, &topics::DECISION)))
}

/// Where an offline policy chose otherwise than the recorded one.
#[derive(Clone, Debug, Serialize)]
pub struct DecisionDiff {
    pub t: f64,
    /// (target or null, action, expected reward).
    pub recorded: (Option<u8>, Option<Action>, f64),
    pub offline: (Option<u8>, Option<Action>, f64),
}

#[derive(Clone, Debug, Serialize)]
pub struct PolicyComparison {
    pub recorded_policy: String,
    pub policy: PolicyName,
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
/// stepper running `dec` offline; compares its choices with the recorded decisions step by step.
pub fn compare_policy(contents: &BagContents, dec: &DeciderNodeParams) -> Result<PolicyComparison> {
    let mut decider = DeciderStepper::from_params(dec)?;
    let mut out = DeciderOutput::default();
    for m in &contents.messages {
        if let Some(s) = on(m, &topics::ARENA_STATE) {
            decider.state(&s, &mut out);
        } else if let Some(s) = on(m, &topics::PLANNER_STATUS) {
            decider.status(&s, &mut out);
        }
    }
    let offline = once_per_step(out.decisions);
    let recorded = recorded_decisions(contents);
    let by_stamp: std::collections::BTreeMap<i64, &sm::Decision> = recorded.iter().map(|d| (d.header.stamp.to_nanos(), d)).collect();
    let (mut compared, mut same, mut differ) = (0, 0, Vec::new());
    let (mut rec_rewards, mut off_rewards) = (Vec::new(), Vec::new());
    let target = |d: &sm::Decision| d.has_target.then_some(d.target);
    for d in &offline {
        let Some(r) = by_stamp.get(&d.header.stamp.to_nanos()) else { continue };
        compared += 1;
        if r.has_target {
            rec_rewards.push(r.expected_reward);
        }
        if d.has_target {
            off_rewards.push(d.expected_reward);
        }
        if target(r) == target(d) && (!r.has_target || r.action == d.action) {
            same += 1;
        } else {
            differ.push(DecisionDiff {
                t: convert::seconds(&d.header.stamp),
                recorded: (target(r), Action::from_index(r.action), r.expected_reward),
                offline: (target(d), Action::from_index(d.action), d.expected_reward),
            });
        }
    }
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    Ok(PolicyComparison {
        recorded_policy: recorded.first().map(|d| d.policy.clone()).unwrap_or_default(),
        policy: decider.policy(),
        compared,
        same,
        differ,
        recorded_reward_mean: mean(&rec_rewards),
        offline_reward_mean: mean(&off_rewards),
    })
}

/// Draws `DIR/trajectories.{png,svg}` (robots' true paths and the drone's, with the
/// accomplished actions) and `DIR/timeline.{png,svg}` from a bag.
pub fn draw(contents: &BagContents, e: &Evaluation, dir: &Path, title: &str) -> Result<()> {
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
    trace.actions = actions(contents).into_iter().filter(|r| r.outcome == ActionOutcome::Accomplished).collect();
    let size = if size <= 20.0 { 20.0 } else { size.ceil() };
    plot::trajectories(dir, "trajectories", &trace, size, title)?;
    let bars: Vec<TimelineBar> = e
        .timeline
        .iter()
        .map(|x| TimelineBar { target: x.target as u8, start: x.t, end: x.end_t.unwrap_or(e.sim_time_s), action: x.action, accomplished: x.outcome == Some(ActionOutcome::Accomplished) })
        .collect();
    plot::timeline(dir, "timeline", &bars, &e.herd_times, e.sim_time_s.max(1.0), trace.robots.len().max(1), &format!("decisions: {title}"))?;
    Ok(())
}

/// What `--reproduce` found.
#[derive(Serialize)]
pub struct Reproduction {
    pub recorded: usize,
    pub replayed: usize,
    pub identical: bool,
    pub first_difference: Option<DecisionDifference>,
}

/// The first decision the replay made otherwise.
#[derive(Serialize)]
pub struct DecisionDifference {
    pub index: usize,
    pub recorded: Option<DecisionText>,
    pub replayed: Option<DecisionText>,
}

/// A decision message, readably.
#[derive(Serialize)]
pub struct DecisionText {
    pub t: f64,
    pub target: Option<u8>,
    pub action: Option<Action>,
    pub predicted_delay_s: f64,
    pub expected_reward: f64,
    pub policy: String,
}

impl From<&sm::Decision> for DecisionText {
    fn from(d: &sm::Decision) -> Self {
        DecisionText { t: convert::seconds(&d.header.stamp), target: d.has_target.then_some(d.target), action: Action::from_index(d.action), predicted_delay_s: d.predicted_delay, expected_reward: d.expected_reward, policy: d.policy.clone() }
    }
}

impl std::fmt::Display for DecisionText {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.target {
            Some(t) => write!(f, "at {:.2} s: robot {t}, {} (predicted delay {:.3} s, reward {:.4})", self.t, action_name(self.action), self.predicted_delay_s, self.expected_reward),
            None => write!(f, "at {:.2} s: wait", self.t),
        }
    }
}

/// What `--json` prints.
#[derive(Serialize)]
pub struct EvalReport {
    #[serde(flatten)]
    pub evaluation: Evaluation,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reproduce: Option<Reproduction>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_comparison: Option<PolicyComparison>,
}

/// An action's name for a line of text ("?" for none).
pub fn action_name(a: Option<Action>) -> &'static str {
    a.map_or("?", Action::as_str)
}

