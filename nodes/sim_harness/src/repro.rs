//! The experiments of `docs/reproduction.md` (`shepherd repro`), each written as a JSON file
//! and a Markdown table into its output directory (the document quotes them); each returns
//! its Markdown for the caller to print.
//!
//! - `readings`: the paper preset's readings (edge rule x turning robot x top-touch
//!   direction) for paper-lut under both executions, then each smaller reading (timer at
//!   t = 0, LUT sampling) changed one at a time from the chosen defaults, and every policy at
//!   the defaults.
//! - `iarc`: every policy under the iarc preset before the firmware v2.2 fixes (the rules
//!   file `docs/rules/iarc-before-v2.2.yaml`) and after (the preset).
//! - `gap`: the closed loop against ideal execution under the iarc preset (issue 17): each
//!   change added to the loop before and removed from the loop after, on the same seeds.

use anyhow::{Context, Result};
use serde::Serialize;
use std::path::{Path, PathBuf};

use game_model::{PresetName, Rules};
use policies::{PolicyName, PolicyOptions, RolloutParams, Sampling, TurningRobot};
use pipeline::decider::PolicySpec;
use crate::batch::{self, Summary};
use crate::delay_fit::FitOptions;
use crate::{assets, Execution, LoopConfig};

/// One measured configuration.
#[derive(Clone, Debug, Serialize)]
pub struct Row {
    pub label: String,
    pub policy: PolicyName,
    pub execution: Execution,
    /// The rules changed from the preset, KEY=VALUE.
    pub rules: Vec<String>,
    pub turning: TurningRobot,
    pub sampling: Sampling,
    pub summary: Summary,
    /// The command that measures this row alone.
    pub command: String,
}

/// A progress display the caller provides (a terminal bar, or nothing).
pub trait Progress {
    fn inc(&self, n: u64);
    fn finish(&self);
}

/// How the experiments run, and where they report as they go.
pub struct Runner {
    /// Episodes per configuration; episode k uses seed `seed + k`.
    pub episodes: usize,
    pub seed: u64,
    /// Samples per LUT cell (paper-lut).
    pub samples: usize,
    /// Weights for the dqn rows.
    pub dqn: Option<PathBuf>,
    /// A line per measured configuration as it is done.
    pub log: Box<dyn Fn(&str)>,
    /// A progress display over `len` configurations named `what`.
    pub progress: Box<dyn Fn(u64, &str) -> Box<dyn Progress>>,
}

impl Runner {
    fn seeds(&self) -> Vec<u64> {
        (0..self.episodes as u64).map(|k| self.seed + k).collect()
    }

    fn spec(&self, cfg: &LoopConfig, policy: PolicyName, turning: TurningRobot, sampling: Sampling) -> Result<PolicySpec> {
        let assets = assets::CachedAssets { dqn: self.dqn.as_deref(), sampling, ..assets::CachedAssets::cached(cfg, self.samples) };
        Ok(PolicySpec::load(policy, &PolicyOptions { turning, rollout: cfg.nodes.decider.rollout.clone() }, &assets)?)
    }

    #[allow(clippy::too_many_arguments)]
    fn run(&self, label: &str, preset: PresetName, rules_file: Option<&Path>, sets: &[String], policy: PolicyName, execution: Execution, turning: TurningRobot, sampling: Sampling) -> Result<Row> {
        let file_param = rules_file.map(|p| p.display().to_string()).unwrap_or_default();
        let rules: Rules = pipeline::rules::load(preset, &file_param, sets)?;
        let cfg = LoopConfig::new(rules).with_execution(execution);
        let spec = self.spec(&cfg, policy, turning, sampling).with_context(|| format!("preparing {label}"))?;
        let eps = batch::run_batch(&cfg, &spec, &self.seeds(), &|| {})?;
        let summary = batch::summarize(&eps);
        let mut command = format!("shepherd sim --preset {preset} --policy {policy} --execution {execution} --episodes {} --seed {}", self.episodes, self.seed);
        if let Some(f) = rules_file {
            command.push_str(&format!(" --rules {}", f.display()));
        }
        for s in sets {
            command.push_str(&format!(" --set {s}"));
        }
        if let (PolicyName::Dqn, Some(f)) = (policy, &self.dqn) {
            command.push_str(&format!(" --dqn {}", f.display()));
        }
        if policy == PolicyName::PaperLut {
            command.push_str(&format!(" --samples {}", self.samples));
            if turning != TurningRobot::default() {
                command.push_str(&format!(" --turning {turning}"));
            }
            if sampling != Sampling::Common {
                command.push_str(&format!(" --sampling {sampling}"));
            }
        }
        (self.log)(&format!("{label:<60} {policy:<9} {execution:<11} herded {:.2} +- {:.2}  d_sum {:.1} +- {:.1} m", summary.herded_mean, summary.herded_ci95, summary.driven_distance_mean_m, summary.driven_distance_ci95_m));
        Ok(Row { label: label.into(), policy, execution, rules: cfg.rules.changes().iter().map(|k| k.to_string()).collect(), turning, sampling, summary, command })
    }
}

fn cell(r: &Row) -> String {
    format!("{:.2} ± {:.2} / {:.1} ± {:.1} m", r.summary.herded_mean, r.summary.herded_ci95, r.summary.driven_distance_mean_m, r.summary.driven_distance_ci95_m)
}

fn write(out: &Path, stem: &str, rows: &[Row], markdown: &str) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    assets::write_json(&out.join(format!("{stem}.json")), &rows)?;
    assets::write_atomic(&out.join(format!("{stem}.md")), markdown.as_bytes())?;
    Ok(())
}

fn sets(s: &[&str]) -> Vec<String> {
    s.iter().map(|x| x.to_string()).collect()
}

/// The factorial table of the paper preset's readings and the one-at-a-time table.
pub fn readings(r: &Runner, out: &Path) -> Result<String> {
    let edges = [("permanent stall", "stall_at_edge"), ("held at the edge, in play", "hold_at_edge")];
    let tops = [("random side", "random_side"), ("with the reversal", "with_reversal")];
    let turnings = [TurningRobot::Current, TurningRobot::Excluded, TurningRobot::AfterTurn, TurningRobot::Natural];
    let executions = [Execution::Ideal, Execution::ClosedLoop];
    let total = (executions.len() * edges.len() * turnings.len() * tops.len()) as u64;
    let pb = (r.progress)(total, "configurations");
    let mut rows = Vec::new();
    let mut md = String::new();
    for execution in executions {
        md.push_str(&format!(
            "\n**paper-lut, {execution} execution** (herded n_sum / driven d_sum, mean ± 95 % CI over seeds {}..{}; M = {}):\n\n| edge rule | target still turning | top touch: random side | top touch: with the reversal |\n|---|---|---|---|\n",
            r.seed,
            r.seed + r.episodes as u64 - 1,
            r.samples
        ));
        for (edge_label, edge) in edges {
            for turning in turnings {
                let mut cells = Vec::new();
                for (top_label, top) in tops {
                    let s = sets(&[&format!("robots.exit_rule={edge}"), &format!("robots.top_touch_turn={top}")]);
                    let row = r.run(&format!("{edge_label}, turning {turning}, top touch {top_label}"), PresetName::Paper, None, &s, PolicyName::PaperLut, execution, turning, Sampling::Common)?;
                    cells.push(cell(&row));
                    rows.push(row);
                    pb.inc(1);
                }
                md.push_str(&format!("| {edge_label} | {turning} | {} | {} |\n", cells[0], cells[1]));
            }
        }
    }
    pb.finish();
    // One reading at a time from the chosen defaults, and every policy at the defaults.
    let mut md2 = String::from("\n| change from the paper preset's defaults | policy | ideal execution | closed loop |\n|---|---|---|---|\n");
    let variants: [(&str, Vec<String>, TurningRobot, Sampling); 6] = [
        ("none (the defaults)", vec![], TurningRobot::Natural, Sampling::Common),
        ("turning robot read at its current heading", vec![], TurningRobot::Current, Sampling::Common),
        ("timer first fires at t = Delta, not t = 0", sets(&["robots.reversal_at_start=false"]), TurningRobot::Natural, Sampling::Common),
        ("LUT elements sampled independently (Alg. 2)", vec![], TurningRobot::Natural, Sampling::Independent),
        ("no heading noise", sets(&["robots.noise_max_heading_change=0"]), TurningRobot::Natural, Sampling::Common),
        ("heading noise +-10 deg per burst", sets(&["robots.noise_max_heading_change=0.17453292519943295"]), TurningRobot::Natural, Sampling::Common),
    ];
    for (label, s, turning, sampling) in &variants {
        let a = r.run(label, PresetName::Paper, None, s, PolicyName::PaperLut, Execution::Ideal, *turning, *sampling)?;
        let b = r.run(label, PresetName::Paper, None, s, PolicyName::PaperLut, Execution::ClosedLoop, *turning, *sampling)?;
        md2.push_str(&format!("| {label} | paper-lut | {} | {} |\n", cell(&a), cell(&b)));
        rows.push(a);
        rows.push(b);
    }
    let mut policies = vec![PolicyName::Rollout, PolicyName::Idle];
    if r.dqn.is_some() {
        policies.push(PolicyName::Dqn);
    }
    for policy in policies {
        let a = r.run("none (the defaults)", PresetName::Paper, None, &[], policy, Execution::Ideal, TurningRobot::default(), Sampling::Common)?;
        let b = r.run("none (the defaults)", PresetName::Paper, None, &[], policy, Execution::ClosedLoop, TurningRobot::default(), Sampling::Common)?;
        md2.push_str(&format!("| none (the defaults) | {policy} | {} | {} |\n", cell(&a), cell(&b)));
        rows.push(a);
        rows.push(b);
    }
    md.push_str(&md2);
    write(out, "readings", &rows, &md)?;
    Ok(md)
}

/// Every policy under the iarc rules before and after the firmware v2.2 fixes.
pub fn iarc(r: &mut Runner, out: &Path, before: &Path, dqn: (Option<PathBuf>, Option<PathBuf>)) -> Result<String> {
    let mut rows = Vec::new();
    let mut md = format!(
        "\n**iarc preset, closed loop** (herded / d_sum, mean ± 95 % CI over seeds {}..{}), before the firmware v2.2 fixes (`--rules {}`) and after (the preset):\n\n| policy | before | after |\n|---|---|---|\n",
        r.seed,
        r.seed + r.episodes as u64 - 1,
        before.display()
    );
    let mut policies = vec![PolicyName::PaperLut, PolicyName::Rollout, PolicyName::Idle];
    if dqn.0.is_some() && dqn.1.is_some() {
        policies.push(PolicyName::Dqn);
    }
    for policy in policies {
        r.dqn = dqn.0.clone();
        let a = r.run("iarc before v2.2 fixes", PresetName::Iarc, Some(before), &[], policy, Execution::ClosedLoop, TurningRobot::default(), Sampling::Common)?;
        r.dqn = dqn.1.clone();
        let b = r.run("iarc (firmware v2.2)", PresetName::Iarc, None, &[], policy, Execution::ClosedLoop, TurningRobot::default(), Sampling::Common)?;
        md.push_str(&format!("| {policy} | {} | {} |\n", cell(&a), cell(&b)));
        rows.push(a);
        rows.push(b);
    }
    write(out, "iarc", &rows, &md)?;
    Ok(md)
}

/// Sec. VII-B's "double U-turn": when in its period the paper-lut policy's head touches
/// take effect (the paper: 15 < t mod T < 20, against human operators' 0-5 s).
pub fn uturn(r: &Runner, out: &Path) -> Result<String> {
    let mut md = format!("\n**When paper-lut's head touches take effect** (time in the reversal period, 2 s bins; share of all head touches over seeds {}..{}):\n\n| execution | 0-2 | 2-4 | 4-6 | 6-8 | 8-10 | 10-12 | 12-14 | 14-16 | 16-18 | 18-20 | head touches | top touches |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n", r.seed, r.seed + r.episodes as u64 - 1);
    let mut all = Vec::new();
    for execution in [Execution::Ideal, Execution::ClosedLoop] {
        let cfg = LoopConfig::new(PresetName::Paper.rules()).with_execution(execution);
        let spec = r.spec(&cfg, PolicyName::PaperLut, TurningRobot::default(), Sampling::Common)?;
        let mut bins = [0u32; 10];
        let mut top = 0u32;
        for seed in r.seeds() {
            let (_, trace) = batch::run_traced(&cfg, &spec, seed)?;
            for a in trace.actions.iter().filter(|a| a.outcome == game_model::interfaces::ActionOutcome::Accomplished) {
                match a.decision.action {
                    game_model::Action::Head => bins[((cfg.rules.time_in_period(a.end_t) / 2.0) as usize).min(9)] += 1,
                    game_model::Action::Top => top += 1,
                    game_model::Action::None => {}
                }
            }
        }
        let n: u32 = bins.iter().sum();
        let cells: Vec<String> = bins.iter().map(|&b| format!("{:.0} %", 100.0 * f64::from(b) / f64::from(n.max(1)))).collect();
        md.push_str(&format!("| {execution} | {} | {n} | {top} |\n", cells.join(" | ")));
        all.push(serde_json::json!({"execution": execution, "head_touches_by_2s_bin": bins, "top_touches": top}));
    }
    // Fig. 6(a)(b): the DQN "prefers a sequence of same action type on a certain target".
    md.push_str(&format!("\n**Consecutive actions on one target** (ideal execution, seeds {}..{}: of the actions that follow an action, the share on the same robot, and with the same operation too):\n\n| policy | same target | same target and operation | actions |\n|---|---|---|---|\n", r.seed, r.seed + r.episodes as u64 - 1));
    let mut policies = vec![PolicyName::PaperLut, PolicyName::Rollout];
    if r.dqn.is_some() {
        policies.push(PolicyName::Dqn);
    }
    for policy in policies {
        let cfg = LoopConfig::new(PresetName::Paper.rules()).with_execution(Execution::Ideal);
        let spec = r.spec(&cfg, policy, TurningRobot::default(), Sampling::Common)?;
        let (mut pairs, mut same, mut same_op, mut n) = (0u32, 0u32, 0u32, 0u32);
        for seed in r.seeds() {
            let (_, trace) = batch::run_traced(&cfg, &spec, seed)?;
            n += trace.actions.len() as u32;
            for w in trace.actions.windows(2) {
                pairs += 1;
                if w[0].decision.target == w[1].decision.target {
                    same += 1;
                    if w[0].decision.action == w[1].decision.action {
                        same_op += 1;
                    }
                }
            }
        }
        let pct = |k: u32| 100.0 * f64::from(k) / f64::from(pairs.max(1));
        md.push_str(&format!("| {policy} | {:.0} % | {:.0} % | {n} |\n", pct(same), pct(same_op)));
        all.push(serde_json::json!({"policy": policy, "pairs": pairs, "same_target": same, "same_target_and_operation": same_op}));
    }
    std::fs::create_dir_all(out)?;
    assets::write_json(&out.join("uturn.json"), &all)?;
    assets::write_atomic(&out.join("uturn.md"), md.as_bytes())?;
    Ok(md)
}

/// One configuration of the closed-loop study: node parameters (`--tune`), how the
/// predictor is fitted, the policy and the execution.
struct GapCase {
    label: &'static str,
    tune: Vec<&'static str>,
    fit: FitOptions,
    policy: PolicyName,
    execution: Execution,
}

/// A measured configuration of the closed-loop study, with its predictor's fit and the
/// per-seed herded counts (for paired differences).
#[derive(Serialize)]
struct GapRow {
    label: String,
    tune: Vec<String>,
    fit: FitOptions,
    policy: PolicyName,
    execution: Execution,
    predictor: game_model::ActionDelayPredictor,
    coverage_fresh: f64,
    coverage_fresh_clear: f64,
    coverage_fresh_obstructed: f64,
    flights_fresh: usize,
    flights_fresh_clear: usize,
    summary: Summary,
    herded: Vec<u32>,
    /// The commands that measure this row alone.
    commands: [String; 2],
}

/// The estimator, the clock, the head-block test and the predictor as they were before issue 17.
const BEFORE: [&str; 3] = ["estimator.apply_actions=false", "estimator.own_clocks=false", "planner.head_contact=any_turn"];

fn gap_cases() -> Vec<GapCase> {
    let plain = |quantile| FitOptions { quantile, obstacle_feature: false };
    let feature = FitOptions::default();
    let case = |label, tune: &[&'static str], fit, policy, execution| GapCase { label, tune: tune.to_vec(), fit, policy, execution };
    let (rollout, closed, ideal) = (PolicyName::Rollout, Execution::ClosedLoop, Execution::Ideal);
    let without = |k: usize| BEFORE.iter().enumerate().filter(|(j, _)| *j != k).map(|(_, s)| *s).collect::<Vec<_>>();
    vec![
        case("before: the loop before issue 17", &BEFORE, plain(0.97), rollout, closed),
        case("before + actions at once", &without(0), plain(0.97), rollout, closed),
        case("before + own reversal phases", &without(1), plain(0.97), rollout, closed),
        case("before + the head block's contact test", &without(2), plain(0.97), rollout, closed),
        case("before + the predictor's obstacle feature", &BEFORE, feature, rollout, closed),
        case("after: all four", &[], feature, rollout, closed),
        case("after - actions at once", &BEFORE[..1], feature, rollout, closed),
        case("after - own reversal phases", &BEFORE[1..2], feature, rollout, closed),
        case("after - the head block's contact test", &BEFORE[2..], feature, rollout, closed),
        case("after - the obstacle feature (plain 97 %)", &[], plain(0.97), rollout, closed),
        case("after, predictor a plain 90 % quantile", &[], plain(0.9), rollout, closed),
        case("after, predictor a plain 80 % quantile", &[], plain(0.8), rollout, closed),
        case("after, predictor a plain 50 % quantile", &[], plain(0.5), rollout, closed),
        case("before, ideal execution", &BEFORE, plain(0.97), rollout, ideal),
        case("after, ideal execution", &[], feature, rollout, ideal),
        case("paper-lut before", &BEFORE, plain(0.97), PolicyName::PaperLut, closed),
        case("paper-lut after", &[], feature, PolicyName::PaperLut, closed),
        case("paper-lut before, ideal execution", &BEFORE, plain(0.97), PolicyName::PaperLut, ideal),
        case("paper-lut after, ideal execution", &[], feature, PolicyName::PaperLut, ideal),
    ]
}

/// Mean and 95 % interval of the per-seed difference `b - a`.
fn paired(a: &[u32], b: &[u32]) -> (f64, f64) {
    batch::mean_ci95(&a.iter().zip(b).map(|(x, y)| f64::from(*y) - f64::from(*x)).collect::<Vec<_>>())
}

/// The closed loop against ideal execution under the iarc rules: issue 17's changes one at
/// a time, both ways, on the same seeds.
pub fn gap(r: &Runner, out: &Path) -> Result<String> {
    let rules = PresetName::Iarc.rules();
    let cases = gap_cases();
    let pb = (r.progress)(cases.len() as u64, "configurations");
    let mut rows: Vec<GapRow> = Vec::new();
    for c in &cases {
        let tune: Vec<String> = c.tune.iter().map(|s| s.to_string()).collect();
        let cfg = crate::tune::tune(&LoopConfig::new(rules.clone()), &tune)?.with_execution(c.execution);
        let (file, report) = assets::fit_predictor_with(&cfg, assets::DEFAULT_FIT_FLIGHTS, 1, c.fit);
        let spec = match c.policy {
            PolicyName::PaperLut => PolicySpec::PaperLut(assets::lut_for(&cfg.rules, &file.predictor, r.samples, 1, Sampling::Common, None, &|_| {})?, TurningRobot::default()),
            _ => PolicySpec::Rollout { predictor: file.predictor.clone(), params: RolloutParams::default() },
        };
        let eps = batch::run_batch(&cfg, &spec, &r.seeds(), &|| {})?;
        let summary = batch::summarize(&eps);
        let flags: String = tune.iter().map(|t| format!(" --tune {t}")).collect();
        let fit_flags = if c.fit.obstacle_feature { String::new() } else { format!(" --no-obstacle-feature --quantile {}", c.fit.quantile) };
        let commands = [
            format!("shepherd delay fit --preset iarc{flags}{fit_flags} --out delay.json"),
            format!("shepherd sim --preset iarc --policy {} --execution {} --episodes {} --seed {} --delay delay.json{flags}{}", c.policy, c.execution, r.episodes, r.seed, if c.policy == PolicyName::PaperLut { format!(" --samples {}", r.samples) } else { String::new() }),
        ];
        (r.log)(&format!("{:<48} herded {:.2} +- {:.2}  lost {:.2}  held {:.0} s", c.label, summary.herded_mean, summary.herded_ci95, summary.lost_mean, summary.hold_s_mean));
        rows.push(GapRow {
            label: c.label.into(),
            tune,
            fit: c.fit,
            policy: c.policy,
            execution: c.execution,
            predictor: file.predictor,
            coverage_fresh: report.coverage_fresh,
            coverage_fresh_clear: report.coverage_fresh_clear,
            coverage_fresh_obstructed: report.coverage_fresh_obstructed,
            flights_fresh: report.flights_fresh,
            flights_fresh_clear: report.flights_fresh_clear,
            herded: eps.iter().map(|e| e.result.score.herded).collect(),
            summary,
            commands,
        });
        pb.inc(1);
    }
    pb.finish();
    // Each row is compared, seed by seed, with the loop before and the loop after of its own
    // policy and execution.
    let same = |x: &GapRow, row: &GapRow| x.policy == row.policy && x.execution == row.execution;
    let before_of = |row: &GapRow| rows.iter().find(|x| same(x, row) && x.tune.len() == BEFORE.len() && !x.fit.obstacle_feature);
    let after_of = |row: &GapRow| rows.iter().find(|x| same(x, row) && x.tune.is_empty() && x.fit == FitOptions::default());
    let mut md = format!(
        "\n**iarc preset, rollout policy unless the row says paper-lut, closed loop unless it says ideal** (seeds {}..{}, mean ± 95 % CI; vs before / vs after: herded minus that of the loop before issue 17 / after it, same policy and execution, paired by seed; held: time the drone waited near its target for the due time, per game; delays per accomplished action; coverage: of the predictor's fresh fit flights, overall (clear path / obstructed, as its detour term reads them); at the decisions: the target's heading after its pending turns, its turning state and its time in period, estimate against truth):\n\n| configuration | herded | vs before | vs after | lost | collisions | held s | delay predicted / flown s | false head blocks | coverage (clear / obstructed) | heading err rad | turning wrong | phase err s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        r.seed,
        r.seed + r.episodes as u64 - 1
    );
    for row in &rows {
        let s = &row.summary;
        let d = |x: Option<&GapRow>| match x {
            Some(x) if !std::ptr::eq(x, row) => {
                let (m, h) = paired(&x.herded, &row.herded);
                format!("{m:+.2} ± {h:.2}")
            }
            _ => String::new(),
        };
        let est = if row.execution == Execution::Ideal { "(true state) | | ".to_string() } else { format!("{:.3} | {:.1} % | {:.2}", s.estimate.heading_error_mean, 100.0 * s.estimate.turning_mismatch, s.estimate.time_in_period_error_mean) };
        let obstructed = if row.flights_fresh > row.flights_fresh_clear { format!("{:.1}", 100.0 * row.coverage_fresh_obstructed) } else { "none".to_string() };
        md.push_str(&format!(
            "| {} | {:.2} ± {:.2} | {} | {} | {:.2} | {} | {:.0} ± {:.0} | {:.2} / {:.2} | {:.2} | {:.1} % ({:.1} / {obstructed}) | {est} |\n",
            row.label,
            s.herded_mean,
            s.herded_ci95,
            d(before_of(row)),
            d(after_of(row)),
            s.lost_mean,
            s.collisions_total,
            s.hold_s_mean,
            s.hold_s_ci95,
            s.predicted_delay_mean_s,
            s.flown_delay_mean_s,
            s.false_head_reports_mean,
            100.0 * row.coverage_fresh,
            100.0 * row.coverage_fresh_clear,
        ));
    }
    md.push_str("\nEach row's two commands (its predictor's fit, then its games) are in `closed-loop.json`.\n");
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    assets::write_json(&out.join("closed-loop.json"), &rows)?;
    assets::write_atomic(&out.join("closed-loop.md"), md.as_bytes())?;
    Ok(md)
}
