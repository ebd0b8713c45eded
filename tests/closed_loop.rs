//! End-to-end tests of the in-process closed loop (plant, sensor, estimator, decider,
//! planner): the node set's own steppers, wired in memory.

use game_model::PresetName;
use policies::{Lut, RolloutParams};
use pipeline::decider::PolicySpec;
use sim_harness::batch as experiments;
use sim_harness::{run_episode, LoopConfig};

fn predictor(cfg: &LoopConfig) -> game_model::ActionDelayPredictor {
    sim_harness::assets::fit_predictor(cfg, 200, 7).0.predictor
}

#[test]
fn same_seed_same_game_bit_for_bit_and_independent_of_threads() {
    let cfg = LoopConfig::new(PresetName::Iarc.rules());
    let spec = PolicySpec::Rollout { predictor: predictor(&cfg), params: RolloutParams::default() };
    let a = experiments::run_batch(&cfg, &spec, &[3, 4], &|| {}).unwrap();
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
    let b = pool.install(|| experiments::run_batch(&cfg, &spec, &[3, 4], &|| {})).unwrap();
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(x.result, y.result);
        let bits = |r: &sim_harness::EpisodeResult| r.final_robots.iter().flatten().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x.result), bits(&y.result));
    }
    assert_ne!(a[0].result.final_robots, a[1].result.final_robots, "different seeds, different games");
}

#[test]
fn fitted_predictor_covers_fresh_flights() {
    // eq. 25: the prediction must not be shorter than the real delay, on flights that
    // were not used for the fit, in at least 95 % of cases.
    for preset in PresetName::ALL {
        let cfg = LoopConfig::new(preset.rules());
        let (_, report) = sim_harness::assets::fit_predictor(&cfg, 300, 11);
        assert!(report.flights_fresh >= 240, "{preset}: only {} fresh flights made contact", report.flights_fresh);
        assert!(report.coverage_fresh >= 0.95, "{preset}: prediction covers only {:.3} of fresh flights", report.coverage_fresh);
        let p = &report.predictor;
        assert!(p.cruise_s_per_m > 0.0, "cruise time grows with distance (Table II)");
        // ...and the bound is tight: a predictor that always answered "60 s" would cover
        // every flight too, and be useless for timing the action (eq. 25).
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        };
        let excess = median(report.fresh_samples.iter().map(|s| p.predict(s.distance, s.action) - s.delay).collect());
        let delay = median(report.fresh_samples.iter().map(|s| s.delay).collect());
        // (The firmware's rules have a tail of flights some 7 s longer, which a 97 % cover
        // lifts every prediction by: today the median iarc flight is over-predicted by 1.3x
        // its delay, the paper's by 0.1x.)
        assert!(excess < 2.0 * delay, "{preset}: in the median flight the prediction exceeds the real delay ({delay} s) by {excess} s");
        // The slope is about 1 / cruise speed.
        assert!((p.cruise_s_per_m - 1.0 / cfg.planner_params().cruise_speed).abs() < 0.15, "{preset}: slope {}", p.cruise_s_per_m);
    }
}

#[test]
fn without_the_drone_the_firmware_game_herds_almost_nothing() {
    // Reference (mission7-rules.md): with no drone, a firmware-accurate simulator sees
    // 0.25 robots over the green edge and 0.79 over other edges per 600 s run.
    let cfg = LoopConfig::new(PresetName::Iarc.rules());
    let (mut herded, mut lost, mut spread) = (0.0, 0.0, 0.0);
    let n = 40;
    for seed in 0..n {
        let r = run_episode(&cfg, seed, &PolicySpec::Idle, None).unwrap();
        herded += f64::from(r.score.herded);
        lost += f64::from(r.score.lost);
        // How far from the 1 m start circle the robots ended.
        spread += r.final_robots.iter().map(|f| ((f[0] - 10.0).powi(2) + (f[1] - 10.0).powi(2)).sqrt()).sum::<f64>() / r.final_robots.len() as f64;
    }
    let (herded, lost, spread) = (herded / n as f64, lost / n as f64, spread / n as f64);
    assert!(herded < 1.0, "herded {herded} per run without a drone");
    assert!(lost < 2.5, "lost {lost} per run without a drone");
    // The robots do play: they wander off the start circle and some leave the arena.
    assert!(spread > 3.0, "robots ended {spread} m from the centre on average: they hardly moved");
    assert!(herded + lost > 0.1, "no robot left the arena in {n} games without a drone");
}

#[test]
fn rollout_beats_the_paper_lut_policy_under_the_firmware_and_both_reach_the_papers_figure_under_its_rules() {
    // Under the paper's rules (read as the model equations) both herd about 9 (seeds 1..100:
    // paper-lut 9.20, rollout 9.44); under the firmware's, the position-blind table falls
    // far behind (2.8 against 5.0).
    for preset in PresetName::ALL {
        let cfg = LoopConfig::new(preset.rules());
        let p = predictor(&cfg);
        let lut = Lut::build(&cfg.rules, &p, 300, 1, &|_| {}).unwrap();
        let seeds: Vec<u64> = (1..=8).collect();
        let paper = experiments::summarize(&experiments::run_batch(&cfg, &PolicySpec::PaperLut(lut, Default::default()), &seeds, &|| {}).unwrap());
        let ours = experiments::summarize(&experiments::run_batch(&cfg, &PolicySpec::Rollout { predictor: p, params: RolloutParams::default() }, &seeds, &|| {}).unwrap());
        if preset == PresetName::Paper {
            assert!(ours.herded_mean >= 8.5 && paper.herded_mean >= 8.5, "paper: rollout {} and paper-lut {} should both herd about 9", ours.herded_mean, paper.herded_mean);
        } else {
            assert!(ours.herded_mean > paper.herded_mean + 1.0, "{preset}: rollout {} vs paper-lut {}", ours.herded_mean, paper.herded_mean);
            assert!(ours.driven_distance_mean_m > paper.driven_distance_mean_m + 10.0, "{preset}");
        }
        assert_eq!(ours.collisions_total, 0, "{preset}: the drone must not touch obstacle robots");
    }
}

#[test]
fn the_paper_lut_policy_uses_both_operations_and_herds() {
    let cfg = LoopConfig::new(PresetName::Paper.rules());
    let lut = Lut::build(&cfg.rules, &predictor(&cfg), 300, 1, &|_| {}).unwrap();
    let spec = PolicySpec::PaperLut(lut, Default::default());
    let (r, trace) = experiments::run_traced(&cfg, &spec, 2).unwrap();
    assert!(r.head_actions > 0 && r.top_actions > 0, "{r:?}");
    assert!(r.score.herded >= 3, "{r:?}");
    // Holding makes actions happen when the decider said (eq. 25), not earlier.
    let early = trace.actions.iter().filter(|a| a.end_t < a.decision.due_time() - 1.0).count();
    assert!(early * 10 <= trace.actions.len(), "{early} of {} actions more than 1 s early", trace.actions.len());
}

#[test]
fn ideal_execution_applies_each_action_exactly_after_its_predicted_delay() {
    // Paper Sec. VII / Alg. 1: the action takes effect at t + t_a on the true state.
    let cfg = LoopConfig::new(PresetName::Paper.rules()).with_execution(sim_harness::Execution::Ideal);
    let lut = Lut::build(&cfg.rules, &predictor(&cfg), 200, 1, &|_| {}).unwrap();
    let (r, trace) = experiments::run_traced(&cfg, &PolicySpec::PaperLut(lut, Default::default()), 3).unwrap();
    let dt = cfg.control().dt();
    assert!(r.accomplished > 20, "{r:?}");
    assert_eq!(r.score.collisions, 0);
    for a in &trace.actions {
        assert!((a.end_t - a.decision.due_time()).abs() <= dt + 1e-9, "acted at {} for a decision due at {}", a.end_t, a.decision.due_time());
        if a.outcome == game_model::interfaces::ActionOutcome::Accomplished {
            let robot = a.decision.target.unwrap() as usize;
            let touched = trace.events.iter().any(|e| {
                (e.t - a.end_t).abs() < 1e-9
                    && matches!((e.kind, a.decision.action), (sim_plant::GameEventKind::HeadTouch { robot: x }, game_model::Action::Head) | (sim_plant::GameEventKind::TopTouch { robot: x }, game_model::Action::Top) if x == robot)
            });
            assert!(touched, "no touch event on robot {robot} at {}", a.end_t);
        }
    }
    // The next decision comes when the previous action is done (t^{k+1} = t^k + t_a^k).
    for w in trace.actions.windows(2) {
        assert!(w[1].decision.t >= w[0].end_t - 1e-9, "{:?} before {:?} ended", w[1].decision, w[0]);
    }
    // Same seed, same game.
    let again = experiments::run_traced(&cfg, &PolicySpec::PaperLut(Lut::build(&cfg.rules, &predictor(&cfg), 200, 1, &|_| {}).unwrap(), Default::default()), 3).unwrap().0;
    assert_eq!(r, again);
}

#[test]
fn rules_change_the_game_the_harness_plays() {
    // A held robot stays in play; a stalled one leaves it. With the drone idle and robots
    // faster, some reach a side edge in every game.
    let mut held = PresetName::Paper.rules();
    held.robots.speed = 0.6;
    let mut stalled = held.clone();
    stalled.robots.exit_rule = game_model::rules::ExitRule::StallAtEdge;
    let (mut n_held, mut n_stalled) = (0, 0);
    for seed in 1..=6 {
        n_held += run_episode(&LoopConfig::new(held.clone()), seed, &PolicySpec::Idle, None).unwrap().score.stalled;
        n_stalled += run_episode(&LoopConfig::new(stalled.clone()), seed, &PolicySpec::Idle, None).unwrap().score.stalled;
    }
    assert_eq!(n_held, 0, "a held robot is never stalled");
    assert!(n_stalled > 0, "with stall_at_edge some robot stalls in 6 games");
}

#[test]
fn dqn_training_is_reproducible_and_learns() {
    use sim_harness::dqn_train::{train, TrainParams};
    let cfg = LoopConfig::new(PresetName::Paper.rules());
    let p = TrainParams { steps: 2_500, hidden: vec![64], eval_every: 2_500, learn_start: 500, epsilon_decay: 0.4, ..TrainParams::default() };
    let pred = predictor(&cfg);
    let a = train(&cfg, &pred, &p, &|_| {}).unwrap();
    let b = train(&cfg, &pred, &p, &|_| {}).unwrap();
    assert_eq!(a.net.to_safetensors(&a.meta).unwrap(), b.net.to_safetensors(&b.meta).unwrap(), "same seed, same weights");
    assert_eq!(a.curve, b.curve);
    let (first, last) = (&a.curve[0], a.curve.last().unwrap());
    assert_eq!(first.steps, 0);
    assert_eq!(last.steps, 2_500);
    // An untrained network herds next to nothing; 2,500 steps of Q-learning do better.
    assert!(last.herded_mean >= first.herded_mean + 1.0 && last.driven_distance_mean_m > first.driven_distance_mean_m + 15.0, "{:?}", a.curve);
    // The targets come from the target network, synchronised every target_every steps: how
    // often changes what is learnt.
    let d = train(&cfg, &pred, &TrainParams { target_every: 100, ..p.clone() }, &|_| {}).unwrap();
    assert_ne!(a.net.to_safetensors(&a.meta).unwrap(), d.net.to_safetensors(&d.meta).unwrap(), "the target network's schedule is used");
    let c = train(&cfg, &pred, &TrainParams { seed: 2, ..p }, &|_| {}).unwrap();
    assert_ne!(a.net.to_safetensors(&a.meta).unwrap(), c.net.to_safetensors(&c.meta).unwrap(), "another seed, other weights");
}
