//! `shepherd eval BAG`: the game's outcome from a recorded bag's ground truth: score, the
//! time of each herd, the decisions, and the action-delay predictor's error against the real
//! delays (decision to accomplished action, from the planner's reports).

use anyhow::{bail, Result};
use serde::Serialize;
use std::path::Path;

use node_runtime::convert;
use node_runtime::raw::decode_exact;
use shepherd_msgs::shepherd_msgs::msg as sm;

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
    pub decisions: usize,
    /// Real minus predicted action delay over accomplished actions, s (negative: early, as eq. 25 wants).
    pub delay_error_mean_s: Option<f64>,
    pub delay_error_max_s: Option<f64>,
    pub messages: usize,
    /// Set when the bag is damaged: what could be read was evaluated.
    pub damaged: Option<String>,
}

fn decode<T: serde::de::DeserializeOwned>(data: &[u8]) -> Option<T> {
    (data.len() >= 4 && data[..2] == [0, 1]).then(|| decode_exact::<T>(&data[4..])).flatten()
}

pub fn evaluate(bag: &Path) -> Result<Evaluation> {
    let (messages, damage) = rosbag::read_all(bag)?;
    let mut score: Option<sm::GameScore> = None;
    let mut truth: Option<sm::ArenaState> = None;
    let mut herd_times: Vec<(u8, f64)> = Vec::new();
    let mut decisions = 0;
    let mut predicted: std::collections::BTreeMap<i64, f64> = Default::default();
    let mut errors = Vec::new();
    for m in &messages {
        match m.topic.as_str() {
            "/sim/score" => score = decode(&m.data).or(score),
            "/sim/ground_truth" => {
                if let Some(t) = decode::<sm::ArenaState>(&m.data) {
                    let at = convert::seconds(&t.header.stamp);
                    for r in &t.robots {
                        if r.status == 1 && !herd_times.iter().any(|(id, _)| *id == r.id) {
                            herd_times.push((r.id, at));
                        }
                    }
                    truth = Some(t);
                }
            }
            "/decider/decision" => {
                if let Some(d) = decode::<sm::Decision>(&m.data) {
                    if d.has_target {
                        decisions += 1;
                        predicted.insert(d.header.stamp.to_nanos(), d.predicted_delay);
                    }
                }
            }
            "/planner/status" => {
                if let Some(s) = decode::<sm::PlannerStatus>(&m.data) {
                    if s.outcome == sm::PlannerStatus::OUTCOME_ACCOMPLISHED {
                        if let Some(p) = predicted.remove(&s.decision_stamp.to_nanos()) {
                            let real = convert::seconds(&s.header.stamp) - convert::seconds(&s.decision_stamp);
                            errors.push(real - p);
                        }
                    }
                }
            }
            _ => {}
        }
    }
    let Some(score) = score else {
        bail!("{}: no /sim/score in the bag ({} messages{})", bag.display(), messages.len(), damage.as_ref().map(|d| format!("; {d}")).unwrap_or_default());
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
        decisions,
        delay_error_mean_s: (!errors.is_empty()).then(|| errors.iter().sum::<f64>() / errors.len() as f64),
        delay_error_max_s: errors.iter().copied().reduce(f64::max),
        messages: messages.len(),
        damaged: damage.map(|d| d.to_string()),
    })
}
