//! `shepherd eval BAG`: the command line of `sim_harness::eval` (a recorded game's outcome,
//! its decision timeline, the predictor's error; offline policy comparison; `--reproduce`).

use anyhow::{Context, Result};

use policies::PolicyName;
use sim_harness::eval::*;

use crate::cli::EvalArgs;

/// `shepherd eval`.
pub fn run(a: EvalArgs) -> Result<()> {
    if a.lut.is_some() && a.policy != Some(PolicyName::PaperLut) {
        anyhow::bail!("--lut is the table of --policy paper-lut; it is not used otherwise");
    }
    let contents = rosbag::read_bag(&a.bag)?;
    for w in &contents.warnings {
        eprintln!("warning: {w}");
    }
    for d in &contents.damage {
        eprintln!("warning: {d}; evaluating what is readable");
    }
    let e = evaluate(&contents, &a.bag)?;
    if !a.json {
        println!("{}: {} messages, game time {:.1} s", a.bag.display(), e.messages, e.sim_time_s);
        println!("  herded {}  d_sum {:.1} m  lost {}  stalled {}  collisions {}", e.herded, e.driven_distance_m, e.lost, e.stalled, e.collisions);
        let times: Vec<String> = e.herd_times.iter().map(|(id, t)| format!("robot {id} at {t:.1} s")).collect();
        println!("  herds: {}", if times.is_empty() { "none".into() } else { times.join(", ") });
        println!("  {} decisions:", e.decisions);
        for x in &e.timeline {
            let outcome = x.outcome.map(|o| format!("{o:?}")).unwrap_or_else(|| "(no outcome)".into());
            println!("    {:6.1} s  robot {}  {:4}  predicted {:5.2} s  reward {:7.2}  -> {} {}", x.t, x.target, x.action.as_str(), x.predicted_delay_s, x.expected_reward, outcome, x.end_t.map(|t| format!("at {t:.1} s")).unwrap_or_default());
        }
        if let Some(t) = &e.tracking {
            println!(
                "  tracking (/arena/state against /sim/ground_truth, {} frames, within {:.1} m): MOTA {:.3}  IDF1 {:.3}  id switches {}  misses {}  false tracks {}  position RMSE {:.3} m  ({} track ids)",
                t.frames, t.threshold_m, t.mota, t.idf1, t.id_switches, t.misses, t.false_positives, t.position_rmse_m, t.tracks
            );
        }
        if let (Some(m), Some(x), Some(p50), Some(p95)) = (e.delay_error_mean_s, e.delay_error_max_s, e.delay_error_p50_s, e.delay_error_p95_s) {
            println!("  real - predicted action delay (decision to accomplished report): mean {m:+.2} s, median {p50:+.2} s, p95 {p95:+.2} s, max {x:+.2} s");
        }
    }
    let mut report = EvalReport { evaluation: e.clone(), reproduce: None, policy_comparison: None };
    if a.policy.is_some() || a.reproduce {
        let rules = (a.rules_file.is_some() || !a.set.is_empty()).then_some((a.rules_file.as_deref(), a.set.as_slice()));
        let (est, mut dec) = recorded_parameters(&a.bag, rules)?;
        if a.reproduce {
            let replayed = replay_decisions(&contents, &est, &dec)?;
            let recorded = recorded_decisions(&contents);
            let first_difference = replayed.iter().zip(&recorded).position(|(x, y)| x != y).or_else(|| (replayed.len() != recorded.len()).then(|| replayed.len().min(recorded.len())));
            let difference = first_difference.map(|k| DecisionDifference { index: k, recorded: recorded.get(k).map(DecisionText::from), replayed: replayed.get(k).map(DecisionText::from) });
            if !a.json {
                match &difference {
                    None => println!("  reproduce: the estimator and decider steppers make all {} recorded decisions exactly", recorded.len()),
                    Some(d) => {
                        println!("  reproduce: decision {} differs ({} recorded, {} replayed):", d.index, recorded.len(), replayed.len());
                        println!("    recorded {}", d.recorded.as_ref().map_or("(none)".into(), |x| x.to_string()));
                        println!("    replayed {}", d.replayed.as_ref().map_or("(none)".into(), |x| x.to_string()));
                    }
                }
            }
            report.reproduce = Some(Reproduction { recorded: recorded.len(), replayed: replayed.len(), identical: difference.is_none(), first_difference: difference });
        }
        if let Some(p) = a.policy {
            dec.policy = p;
            if let Some(l) = &a.lut {
                dec.lut_file = l.display().to_string();
            }
            sim_harness::assets::provide_decider_assets(&mut dec, &Default::default())?;
            let c = compare_policy(&contents, &dec).with_context(|| format!("replaying {} through policy {p}", a.bag.display()))?;
            if !a.json {
                println!("  policy {} offline vs recorded {}: {} of {} idle-planner steps chose the same; {} differ", c.policy, c.recorded_policy, c.same, c.compared, c.differ.len());
                if let (Some(r), Some(o)) = (c.recorded_reward_mean, c.offline_reward_mean) {
                    println!("  mean expected reward of the choices with a target: recorded {r:.2}, offline {o:.2}");
                }
                for d in c.differ.iter().filter(|d| d.recorded.0.is_some() || d.offline.0.is_some()).take(20) {
                    println!("    {:6.1} s  recorded {:?} {} ({:.2})  offline {:?} {} ({:.2})", d.t, d.recorded.0, action_name(d.recorded.1), d.recorded.2, d.offline.0, action_name(d.offline.1), d.offline.2);
                }
            }
            report.policy_comparison = Some(c);
        }
    }
    if let Some(dir) = &a.plot {
        draw(&contents, &e, dir, a.bag.file_name().and_then(|s| s.to_str()).unwrap_or("bag"))?;
        if !a.json {
            println!("  pictures: {}/trajectories.png, {}/timeline.png (and .svg)", dir.display(), dir.display());
        }
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    }
    if report.reproduce.as_ref().is_some_and(|r| !r.identical) {
        anyhow::bail!("--reproduce: the replay does not make the recorded decisions");
    }
    Ok(())
}
