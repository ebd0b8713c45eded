//! `shepherd delay fit`: the action-delay predictor (eqs. 24-25) fitted by flying the node
//! set's steppers in process.

use anyhow::Result;
use std::time::Instant;

use sim_harness::{assets, LoopConfig};

use crate::cli::DelayFitArgs;

pub fn fit(a: DelayFitArgs) -> Result<()> {
    let cfg = LoopConfig::new(a.rules.rules()?);
    let start = Instant::now();
    let (file, report) = assets::fit_predictor(&cfg, a.flights, a.seed);
    let secs = start.elapsed().as_secs_f64();
    assets::write_json(&a.out, &file)?;
    let p = &file.predictor;
    println!(
        "wrote {}: t_a(d) = {:.2} s + {:.3} s/m * d + t_tr {:.2} s + t_ap (head {:.2} s, top {:.2} s)\n  covers {:.1} % of {} fitting flights and {:.1} % of {} fresh flights; {} flights without contact; {secs:.1} s",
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
        report.failures
    );
    Ok(())
}
