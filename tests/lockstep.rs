//! Lockstep does not depend on arrival order: each stepper, fed a game's messages with its
//! topics interleaved at random (each topic in order, as one DDS writer delivers it) and
//! with samples sent twice (as a re-sent step is), publishes exactly what it publishes when
//! they come in the order of the game, once per step.

use game_model::{ActionDelayPredictor, PresetName};
use policies::RolloutParams;
use pipeline::decider::{DeciderOutput, PolicySpec};
use pipeline::estimator::EstimatorOutput;
use pipeline::planner::PlannerOutput;
use shepherd_msgs::nav_msgs::msg::Odometry;
use shepherd_msgs::shepherd_msgs::msg as sm;
use sim_harness::game::StepRecord;
use sim_harness::LoopConfig;

const STEPS: usize = 1500;

fn setup() -> (LoopConfig, PolicySpec) {
    let cfg = LoopConfig::new(PresetName::Paper.rules());
    let predictor = ActionDelayPredictor { cruise_intercept_s: 1.0, cruise_s_per_m: 0.35, track_s: 0.8, approach_head_s: 2.2, approach_top_s: 1.4, detour_clearance_m: 0.0, detour_s_per_m: 0.0 };
    (cfg, PolicySpec::Rollout { predictor, params: RolloutParams::default() })
}

/// A tiny seeded generator for the interleavings.
struct Lcg(u64);

impl Lcg {
    fn below(&mut self, n: usize) -> usize {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        ((self.0 >> 33) as usize) % n
    }
}

/// The messages of several topics, each in order, interleaved at random, every fourth
/// sample (on average) delivered twice in a row.
fn interleave<M: Clone>(topics: Vec<Vec<M>>, seed: u64) -> Vec<M> {
    let mut rng = Lcg(seed);
    let mut queues: Vec<std::collections::VecDeque<M>> = topics.into_iter().map(Into::into).collect();
    let mut out = Vec::new();
    while queues.iter().any(|q| !q.is_empty()) {
        let open: Vec<usize> = (0..queues.len()).filter(|&k| !queues[k].is_empty()).collect();
        let m = queues[open[rng.below(open.len())]].pop_front().unwrap();
        if rng.below(4) == 0 {
            out.push(m.clone());
        }
        out.push(m);
    }
    out
}

/// Messages with one per stamp (the first), as a subscriber that drops re-sent steps sees them.
fn once<T: Clone>(items: &[T], stamp: impl Fn(&T) -> i64) -> Vec<T> {
    let mut seen = std::collections::BTreeSet::new();
    items.iter().filter(|m| seen.insert(stamp(m))).cloned().collect()
}

fn assert_same<T: PartialEq + std::fmt::Debug>(what: &str, got: &[T], want: &[T]) {
    if let Some(k) = (0..got.len().min(want.len())).find(|&k| got[k] != want[k]) {
        panic!("{what} depend on arrival order: the {k}th of {} differs:\n{:?}\nvs\n{:?}", want.len(), got[k], want[k]);
    }
    assert_eq!(got.len(), want.len(), "{what}: how many");
}

#[derive(Clone)]
enum EstIn {
    Detections(sm::Detections),
    Odometry(Odometry),
    Status(sm::PlannerStatus),
}

#[derive(Clone)]
enum DecIn {
    State(sm::ArenaState),
    Status(sm::PlannerStatus),
}

#[derive(Clone)]
enum PlanIn {
    State(sm::ArenaState),
    Decision(sm::Decision),
}

#[test]
fn estimator_decider_and_planner_publish_the_same_whatever_the_interleaving() {
    let (cfg, spec) = setup();
    // A 30 s in-process game: what the plant sent the estimator, and the planner's reports.
    let mut set = cfg.node_set(&spec, 3);
    let mut rec = StepRecord::default();
    let (mut detections, mut odometry, mut statuses) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..STEPS {
        set.step(&mut rec).unwrap();
        detections.extend_from_slice(set.published(&pipeline::topics::DETECTIONS));
        odometry.extend_from_slice(set.published(&pipeline::topics::DRONE_ODOM));
        statuses.extend(rec.statuses.iter().cloned());
    }
    assert!(statuses.iter().any(|s| s.phase != sm::PlannerStatus::PHASE_IDLE), "the drone flew in the recorded game");

    // The game's own order, step by step: as the in-process node set delivers it.
    let in_game_order = |d: &mut dyn FnMut(EstIn)| {
        let mut det = detections.iter();
        let mut next_det = det.next();
        for (k, o) in odometry.iter().enumerate() {
            if let Some(m) = next_det.filter(|m| m.header.stamp == o.header.stamp) {
                d(EstIn::Detections(m.clone()));
                next_det = det.next();
            }
            d(EstIn::Odometry(o.clone()));
            d(EstIn::Status(statuses[k].clone()));
        }
    };
    let run_estimator = |feed: &dyn Fn(&mut dyn FnMut(EstIn))| {
        let mut est = cfg.estimator(&cfg.rules, 0);
        let mut out = EstimatorOutput::default();
        feed(&mut |m| match m {
            EstIn::Detections(m) => est.detections(&m, &mut out),
            EstIn::Odometry(m) => est.odometry(&m, &mut out),
            EstIn::Status(m) => est.status(&m, &mut out),
        });
        assert!(out.bad.is_empty(), "{:?}", out.bad);
        out.states
    };
    let states = run_estimator(&in_game_order);
    assert_eq!(states.len(), STEPS);
    for seed in 1..=3 {
        let mixed = interleave(vec![detections.iter().cloned().map(EstIn::Detections).collect(), odometry.iter().cloned().map(EstIn::Odometry).collect(), statuses.iter().cloned().map(EstIn::Status).collect()], seed);
        let got = run_estimator(&|d: &mut dyn FnMut(EstIn)| mixed.iter().cloned().for_each(&mut *d));
        assert!(got.len() > STEPS, "re-sent odometry is answered again");
        assert_same("the estimator's states", &once(&got, |s| s.header.stamp.to_nanos()), &states);
    }

    // The decider, on those states and the planner's reports.
    let run_decider = |msgs: &[DecIn]| {
        let mut dec = cfg.decider(&spec, 3);
        let mut out = DeciderOutput::default();
        for m in msgs {
            match m {
                DecIn::State(m) => dec.state(m, &mut out),
                DecIn::Status(m) => dec.status(m, &mut out),
            }
        }
        assert!(out.bad.is_empty(), "{:?}", out.bad);
        out.decisions
    };
    let ordered: Vec<DecIn> = states.iter().zip(&statuses).flat_map(|(s, st)| [DecIn::State(s.clone()), DecIn::Status(st.clone())]).collect();
    let decisions = run_decider(&ordered);
    assert!(decisions.iter().any(|d| d.has_target), "the decider chose actions");
    // A decision at step k exactly when the planner reported idle after step k - 1 (the
    // first step has no report: the drone starts idle).
    let decided: std::collections::BTreeSet<i64> = decisions.iter().map(|d| d.header.stamp.to_nanos()).collect();
    assert_eq!(decided.len(), decisions.len(), "one decision per step");
    for (k, s) in states.iter().enumerate() {
        let idle = k == 0 || statuses[k - 1].phase == sm::PlannerStatus::PHASE_IDLE;
        assert_eq!(decided.contains(&s.header.stamp.to_nanos()), idle, "step {k}: a decision only where the planner was idle after the step before");
    }
    for seed in 1..=3 {
        let mixed = interleave(vec![states.iter().cloned().map(DecIn::State).collect(), statuses.iter().cloned().map(DecIn::Status).collect()], seed);
        assert_same("the decider's decisions", &once(&run_decider(&mixed), |d| d.header.stamp.to_nanos()), &decisions);
    }

    // The planner, on those states and decisions.
    let run_planner = |msgs: &[PlanIn]| {
        let mut plan = cfg.planner(&cfg.rules, &cfg.nodes.trajectory_planner);
        let mut out = PlannerOutput::default();
        for m in msgs {
            match m {
                PlanIn::State(m) => plan.state(m, &mut out),
                PlanIn::Decision(m) => plan.decision(m, &mut out),
            }
        }
        assert!(out.bad.is_empty(), "{:?}", out.bad);
        // Setpoints carry NaN (not controlled): compare their bytes.
        out.steps().map(|(sp, st)| (node_runtime::raw::encode(sp), st.clone())).collect::<Vec<_>>()
    };
    let ordered: Vec<PlanIn> = states.iter().flat_map(|s| decisions.iter().filter(|d| d.header.stamp == s.header.stamp).cloned().map(PlanIn::Decision).chain([PlanIn::State(s.clone())]).collect::<Vec<_>>()).collect();
    let steps = run_planner(&ordered);
    assert_same("in the game's order, the planner's reports", &steps.iter().map(|(_, s)| s.clone()).collect::<Vec<_>>(), &statuses);
    for seed in 1..=3 {
        let mixed = interleave(vec![states.iter().cloned().map(PlanIn::State).collect(), decisions.iter().cloned().map(PlanIn::Decision).collect()], seed);
        assert_same("the planner's setpoints and reports", &once(&run_planner(&mixed), |(_, s)| s.header.stamp.to_nanos()), &steps);
    }
}

/// Issue 23: in process the wiring carries what some stepper reads and no more. The plant
/// writes ground truth only on sensor steps (its one reader, the sensor, draws on those
/// alone: 50 Hz control, 10 Hz sensor, so steps 0, 5, 10, ...), one frame follows each;
/// odometry, which the estimator steps on, goes every step.
#[test]
fn in_process_the_wiring_builds_only_what_is_read() {
    let (cfg, spec) = setup();
    assert_eq!(cfg.sensor_period(), 5, "the default rates: 50 Hz control, 10 Hz sensor");
    let mut set = cfg.node_set(&spec, 4);
    let mut rec = StepRecord::default();
    for k in 0..100u64 {
        set.step(&mut rec).unwrap();
        let want = usize::from(k % 5 == 0);
        assert_eq!(set.published(&pipeline::topics::GROUND_TRUTH).len(), want, "step {k}: ground truth");
        assert_eq!(set.published(&pipeline::topics::DETECTIONS).len(), want, "step {k}: detections");
        assert_eq!(set.published(&pipeline::topics::DRONE_ODOM).len(), 1, "step {k}: odometry");
    }
}
