//! `shepherd delay fit`: the action-delay predictor (eqs. 24-25) fitted by flying the node
//! set's steppers in process.

use anyhow::Result;
use std::time::Instant;

use sim_harness::delay_fit::FitOptions;
use sim_harness::assets;

use crate::cli::DelayFitArgs;

pub fn fit(a: DelayFitArgs) -> Result<()> {
    let cfg = a.tune.config(a.rules.rules()?)?;
    let start = Instant::now();
    let options = FitOptions { quantile: a.quantile, obstacle_feature: !a.no_obstacle_feature };
    let (file, report) = assets::fit_predictor_with(&cfg, a.flights, a.seed, options);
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
