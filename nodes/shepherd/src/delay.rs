//! `shepherd delay fit`: the action-delay predictor (eqs. 24-25) fitted by flying the node
//! set's steppers in process, or on the actions of recorded games (`--bags`).

use anyhow::{bail, Context, Result};
use std::path::PathBuf;
use std::time::Instant;

use sim_harness::delay_fit::FitOptions;
use sim_harness::assets;

use crate::cli::DelayFitArgs;

pub fn fit(a: DelayFitArgs) -> Result<()> {
    let cfg = a.tune.config(a.rules.rules()?)?;
    let start = Instant::now();
    let options = FitOptions { quantile: a.quantile, obstacle_feature: !a.no_obstacle_feature };
    let (file, report) = if a.bags.is_empty() {
        assets::fit_predictor_with(&cfg, a.flights, a.seed, options)
    } else {
        let fit = recorded_flights(&a.bags, &cfg.rules)?;
        let check = recorded_flights(&a.check_bags, &cfg.rules)?;
        for (what, f) in [("--bags", &fit), ("--check-bags", &check)] {
            println!("{what}: {} accomplished actions, {} flights ({} without their arena state or target)", f.accomplished, f.samples.len(), f.unmatched);
            if f.samples.is_empty() {
                bail!("{what}: no accomplished action to fit on or check with");
            }
        }
        let mean = |v: Vec<f64>| if v.is_empty() { f64::NAN } else { v.iter().sum::<f64>() / v.len() as f64 };
        for action in [game_model::Action::Head, game_model::Action::Top] {
            let of: Vec<_> = fit.samples.iter().chain(&check.samples).filter(|s| s.action == action).collect();
            println!(
                "  {action:?}: {} flights, mean delay {:.2} s at a mean distance of {:.2} m (cruise {:.2} s, track {:.2} s, approach {:.2} s)",
                of.len(),
                mean(of.iter().map(|s| s.delay).collect()),
                mean(of.iter().map(|s| s.distance).collect()),
                mean(of.iter().map(|s| s.phases[0]).collect()),
                mean(of.iter().map(|s| s.phases[1]).collect()),
                mean(of.iter().map(|s| s.phases[2]).collect())
            );
        }
        if let Some(path) = &a.against {
            let other = pipeline::decider::assets::PredictorFile::load(path, &cfg.rules)?;
            let (coverage, excess) = sim_harness::delay_fit::check(&cfg.rules, &other.predictor, &check.samples);
            println!("{} on the check flights: covers {:.1} %, over-predicts by {:.2} s on average", path.display(), 100.0 * coverage, excess);
        }
        let label = format!("{} recorded games ({} actions), checked on {} ({} actions)", a.bags.len(), fit.samples.len(), a.check_bags.len(), check.samples.len());
        assets::fit_predictor_on(&cfg.rules, fit.samples, check.samples, options, label)
    };
    let secs = start.elapsed().as_secs_f64();
    assets::write_json(&a.out, &file)?;
    if let Some(path) = &a.flights_out {
        assets::write_json(path, &report.fresh_samples)?;
    }
    let p = &file.predictor;
    let detour = if p.detour_s_per_m > 0.0 { format!(" + {:.2} s/m * max(0, {:.1} m - clearance)", p.detour_s_per_m, p.detour_clearance_m) } else { String::new() };
    println!(
        "wrote {}: t_a(d) = {:.2} s + {:.3} s/m * d + t_tr {:.2} s + t_ap (head {:.2} s, top {:.2} s){detour}\n  covers {:.1} % of {} fitting flights and {:.1} % of {} fresh flights ({:.1} % of the {} on a clear path, {:.1} % of the {} others); over-predicts fresh flights by {:.2} s on average, clear ones by {:.2} s; {} flights without contact; {secs:.1} s",
        a.out.display(),
        p.cruise_intercept_s,
        p.cruise_s_per_m,
        p.track_s,
        p.approach_head_s,
        p.approach_top_s,
        100.0 * report.coverage_fit,
        report.flights_fit,
        100.0 * report.coverage_fresh,
        report.flights_fresh,
        100.0 * report.coverage_fresh_clear,
        report.flights_fresh_clear,
        100.0 * report.coverage_fresh_obstructed,
        report.flights_fresh - report.flights_fresh_clear,
        report.excess_fresh_s,
        report.excess_fresh_clear_s,
        report.failures
    );
    Ok(())
}

/// The flights of every bag in `bags`; a bag recorded under other rules than `rules` (by its
/// launch record) is refused, naming it.
fn recorded_flights(bags: &[PathBuf], rules: &game_model::Rules) -> Result<sim_harness::delay_fit::RecordedFlights> {
    let mut all = sim_harness::delay_fit::RecordedFlights::default();
    for bag in bags {
        let contents = rosbag::read_bag(bag).with_context(|| format!("reading {}", bag.display()))?;
        if let Some(d) = contents.damage.first() {
            log::warn!("{}: damaged ({d}); fitting on what could be read", bag.display());
        }
        if let Some(recorded) = sim_harness::eval::recorded_rules(bag)? {
            if recorded.fingerprint() != rules.fingerprint() {
                bail!("{} was recorded under the {} rules, not the {} rules of this fit: give the same --preset/--rules/--set", bag.display(), recorded.describe(), rules.describe());
            }
        }
        all.extend(sim_harness::delay_fit::samples_from_bag(&contents));
    }
    Ok(all)
}
