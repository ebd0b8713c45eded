//! The actions of a game, from its decision and planner-status messages: each decision
//! with a target, and the outcome the planner reported for it. Fed by the in-process game
//! and by `shepherd eval` from a bag, so both count the same way.

use std::collections::BTreeMap;

use game_model::interfaces::{ActionOutcome, Decision};
use game_model::Action;
use pipeline::convert;
use serde::Serialize;
use shepherd_msgs::shepherd_msgs::msg as sm;

/// One action the decider chose, and what became of it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ActionRecord {
    pub decision: Decision,
    /// `InProgress` when the planner never reported an outcome.
    pub outcome: ActionOutcome,
    /// Game time the planner reported the outcome, s (the decision time when it did not).
    pub end_t: f64,
    /// Cruise, track, approach durations, s.
    pub phase_durations: [f64; 3],
    /// Of the track time, the hold for the due time, s.
    pub hold_s: f64,
}

impl ActionRecord {
    pub fn ended(&self) -> bool {
        self.outcome != ActionOutcome::InProgress
    }
}

/// Counts over a game's actions.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ActionCounts {
    pub accomplished: u32,
    /// Ended otherwise (target gone, timeout, obstacle, superseded).
    pub failed: u32,
    /// Accomplished head touches (landings in front) and top touches.
    pub head: u32,
    pub top: u32,
}

/// What a game's actions cost in time and how truly they were reported.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ActionStats {
    /// Head blocks reported accomplished with no head touch of that robot in the plant
    /// between the decision and the report.
    pub false_head_reports: u32,
    /// The same for top touches.
    pub false_top_reports: u32,
    /// Time the drone held near its target for the due time (eq. 25), s, over the game.
    pub hold_s: f64,
    /// Sums over the accomplished actions of the predicted delay and of the delay flown
    /// (decision to the planner's report), s.
    pub predicted_delay_s: f64,
    pub flown_delay_s: f64,
}

impl ActionStats {
    /// The stats of `records`, checked against the true contacts `contact(robot, action,
    /// from, to)` says happened (the plant's events).
    pub fn of(records: &[ActionRecord], contact: impl Fn(u32, Action, f64, f64) -> bool) -> ActionStats {
        let mut st = ActionStats::default();
        for r in records.iter().filter(|r| r.ended()) {
            st.hold_s += r.hold_s;
            if r.outcome != ActionOutcome::Accomplished {
                continue;
            }
            st.predicted_delay_s += r.decision.predicted_delay;
            st.flown_delay_s += r.end_t - r.decision.t;
            let Some(target) = r.decision.target else { continue };
            if !contact(target, r.decision.action, r.decision.t, r.end_t) {
                match r.decision.action {
                    Action::Head => st.false_head_reports += 1,
                    _ => st.false_top_reports += 1,
                }
            }
        }
        st
    }
}

/// Decisions with a target, in order, matched to their outcomes by decision stamp.
#[derive(Default)]
pub struct ActionLog {
    records: Vec<ActionRecord>,
    open: BTreeMap<i64, usize>,
}

impl ActionLog {
    /// A decision message. One re-sent for the same step (a node answers a re-sent step
    /// again) counts once; decisions to wait are not actions.
    pub fn decision(&mut self, m: &sm::Decision) {
        let stamp = m.header.stamp.to_nanos();
        if !m.has_target || self.open.contains_key(&stamp) || self.records.last().is_some_and(|r| game_model::time::to_nanos(r.decision.t) == stamp) {
            return;
        }
        let Ok(decision) = convert::decision_from(m) else { return };
        self.open.insert(stamp, self.records.len());
        self.records.push(ActionRecord { decision, outcome: ActionOutcome::InProgress, end_t: decision.t, phase_durations: [0.0; 3], hold_s: 0.0 });
    }

    /// A planner status message: closes the action it reports the outcome of.
    pub fn status(&mut self, m: &sm::PlannerStatus) {
        if m.outcome == sm::PlannerStatus::OUTCOME_IN_PROGRESS {
            return;
        }
        let Some(k) = self.open.remove(&m.decision_stamp.to_nanos()) else { return };
        let Ok(s) = convert::status_from(m) else { return };
        let r = &mut self.records[k];
        r.outcome = s.outcome;
        r.end_t = s.t;
        r.phase_durations = s.phase_durations;
        r.hold_s = s.hold_duration;
    }

    pub fn records(&self) -> Vec<ActionRecord> {
        self.records.clone()
    }

    pub fn counts(records: &[ActionRecord]) -> ActionCounts {
        let mut c = ActionCounts::default();
        for r in records.iter().filter(|r| r.ended()) {
            if r.outcome == ActionOutcome::Accomplished {
                c.accomplished += 1;
                match r.decision.action {
                    Action::Head => c.head += 1,
                    _ => c.top += 1,
                }
            } else {
                c.failed += 1;
            }
        }
        c
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shepherd_msgs::builtin_interfaces::msg::Time;

    fn decision(t_ns: i64, target: Option<u8>) -> sm::Decision {
        let mut m = sm::Decision { has_target: target.is_some(), target: target.unwrap_or(0), action: sm::Decision::ACTION_TOP, predicted_delay: 4.0, ..Default::default() };
        m.header.stamp = Time::from_nanos(t_ns);
        m
    }

    fn status(t_ns: i64, decided_ns: i64, outcome: u8) -> sm::PlannerStatus {
        let mut m = sm::PlannerStatus { outcome, decision_stamp: Time::from_nanos(decided_ns), cruise_duration: 1.5, ..Default::default() };
        m.header.stamp = Time::from_nanos(t_ns);
        m
    }

    #[test]
    fn decisions_meet_their_outcomes_once() {
        let mut log = ActionLog::default();
        log.decision(&decision(1_000_000_000, Some(3)));
        log.decision(&decision(1_000_000_000, Some(3)));
        log.decision(&decision(1_020_000_000, None));
        log.status(&status(2_000_000_000, 1_000_000_000, sm::PlannerStatus::OUTCOME_IN_PROGRESS));
        log.status(&status(5_000_000_000, 1_000_000_000, sm::PlannerStatus::OUTCOME_ACCOMPLISHED));
        log.decision(&decision(6_000_000_000, Some(4)));
        log.status(&status(9_000_000_000, 6_000_000_000, sm::PlannerStatus::OUTCOME_TARGET_GONE));
        log.decision(&decision(10_000_000_000, Some(5)));
        let r = log.records();
        assert_eq!(r.len(), 3, "a re-sent decision counts once, a wait is no action");
        assert_eq!((r[0].outcome, r[0].end_t, r[0].phase_durations[0]), (ActionOutcome::Accomplished, 5.0, 1.5));
        assert_eq!(r[1].outcome, ActionOutcome::TargetGone);
        assert!(!r[2].ended(), "no outcome yet");
        assert_eq!(ActionLog::counts(&r), ActionCounts { accomplished: 1, failed: 1, head: 0, top: 1 });
    }
}
