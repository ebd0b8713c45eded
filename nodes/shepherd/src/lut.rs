//! `shepherd lut build` (Algorithm 2) and `shepherd lut sweep` (paper Fig. 7(c)).

use anyhow::Result;
use std::time::Instant;

use policies::{Lut, LutAxes};
use pipeline::decider::PolicySpec;
use sim_harness::plot::{self, SweepRow};
use sim_harness::{assets, batch};

use crate::cli::{LutBuildArgs, LutSweepArgs};
use crate::ui::progress;

pub fn build(a: LutBuildArgs, quiet: bool) -> Result<()> {
    let cfg = a.common.tune.config(a.common.rules.rules()?)?;
    let predictor = assets::predictor_for(&cfg, a.common.delay.as_deref())?;
    let pb = progress(quiet, LutAxes::table_i(&cfg.rules).state_cells() as u64, "LUT cells");
    let start = Instant::now();
    let lut = Lut::build_with(&cfg.rules, &predictor, a.samples, a.seed, a.sampling, &|n| pb.inc(n as u64))?;
    let secs = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    assets::write_atomic(&a.out, lut.to_json().as_bytes())?;
    let total = (lut.meta.axes.cells() * a.samples) as f64;
    println!(
        "wrote {} ({} rules, M = {}, {} cells): built in {secs:.2} s on {} threads, {:.2} M samples/s",
        a.out.display(),
        cfg.rules.describe(),
        a.samples,
        lut.meta.axes.cells(),
        rayon::current_num_threads(),
        total / secs / 1e6
    );
    Ok(())
}

pub fn sweep(a: LutSweepArgs, quiet: bool) -> Result<()> {
    anyhow::ensure!(a.to >= a.from, "need --from <= --to");
    let cfg = a.common.tune.config(a.common.rules.rules()?)?.with_execution(a.execution);
    let predictor = assets::predictor_for(&cfg, a.common.delay.as_deref())?;
    let ms: Vec<usize> = (a.from..=a.to).step_by(a.step).collect();
    let pb = progress(quiet, ms.len() as u64, "M values");
    let seeds: Vec<u64> = (0..a.episodes as u64).map(|k| a.seed.wrapping_add(k)).collect();
    let mut rows = Vec::new();
    let reference = Lut::build_with(&cfg.rules, &predictor, *ms.last().expect("from <= to gives at least one M"), 1, a.sampling, &|_| {})?;
    for &m in &ms {
        let lut = Lut::build_with(&cfg.rules, &predictor, m, 1, a.sampling, &|_| {})?;
        let argmax_agreement = lut.argmax_agreement(&reference);
        let eps = batch::run_batch(&cfg, &PolicySpec::PaperLut(lut, a.turning), &seeds, &|| {})?;
        let s = batch::summarize(&eps);
        rows.push(SweepRow { samples: m, herded_mean: s.herded_mean, herded_ci95: s.herded_ci95, driven_distance_mean_m: s.driven_distance_mean_m, driven_distance_ci95_m: s.driven_distance_ci95_m, argmax_agreement });
        pb.inc(1);
    }
    pb.finish_and_clear();
    let mut csv = String::from("samples_per_cell,herded_mean,herded_ci95,driven_distance_mean_m,driven_distance_ci95_m,argmax_agreement\n");
    println!("{:>6} {:>14} {:>16} {:>10}", "M", "n_sum", "d_sum(m)", "agreement");
    for r in &rows {
        println!("{:>6} {:>7.2} ± {:<4.2} {:>7.1} ± {:<5.1} {:>10.3}", r.samples, r.herded_mean, r.herded_ci95, r.driven_distance_mean_m, r.driven_distance_ci95_m, r.argmax_agreement);
        csv.push_str(&format!("{},{},{},{},{},{}\n", r.samples, r.herded_mean, r.herded_ci95, r.driven_distance_mean_m, r.driven_distance_ci95_m, r.argmax_agreement));
    }
    let stem = format!("lut-sweep-{}", a.common.rules.preset);
    assets::write_atomic(&a.out.join(format!("{stem}.csv")), csv.as_bytes())?;
    assets::write_json(&a.out.join(format!("{stem}.json")), &rows)?;
    plot::sweep(&a.out, &stem, &rows, &format!("paper-lut, {} rules, {} execution, {} sampling, {} episodes per M", cfg.rules.describe(), cfg.execution, a.sampling, a.episodes))?;
    println!("table and picture in {}", a.out.display());
    Ok(())
}
