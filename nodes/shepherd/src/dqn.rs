//! `shepherd dqn train`: the DQN of Algorithm 1 trained in ideal execution, with a progress
//! bar; writes the weights (safetensors) and the learning curve (paper Fig. 6(c)).

use anyhow::{Context, Result};
use std::time::Instant;

use sim_harness::dqn_train::{self, TrainParams};
use sim_harness::{assets, plot};

use crate::cli::DqnTrainArgs;
use crate::ui::progress;

pub fn train(a: DqnTrainArgs, quiet: bool) -> Result<()> {
    // candle's matrix products take their thread count from RAYON_NUM_THREADS at each call;
    // one thread makes the run reproducible bit for bit. Set before any thread starts.
    // SAFETY: no other thread exists yet in this process (the command runs on main).
    unsafe { std::env::set_var("RAYON_NUM_THREADS", a.threads.to_string()) };
    let cfg = a.common.tune.config(a.common.rules.rules()?)?;
    let predictor = assets::predictor_for(&cfg, a.common.delay.as_deref())?;
    let p = TrainParams { steps: a.steps, hidden: a.layers.iter().map(|&l| l as usize).collect(), gamma: a.gamma, learning_rate: a.lr, eval_every: a.eval_every, seed: a.seed, ..TrainParams::default() };
    let pb = progress(quiet, a.steps, "training steps");
    let start = Instant::now();
    let trained = dqn_train::train(&cfg, &predictor, &p, &|n| pb.inc(n)).context("training the DQN")?;
    let secs = start.elapsed().as_secs_f64();
    pb.finish_and_clear();
    let bytes = trained.net.to_safetensors(&trained.meta)?;
    assets::write_atomic(&a.out, &bytes)?;
    let dir = a.plot.clone().unwrap_or_else(|| a.out.parent().filter(|p| !p.as_os_str().is_empty()).map(|p| p.to_path_buf()).unwrap_or_else(|| ".".into()));
    let stem = a.out.file_stem().and_then(|s| s.to_str()).unwrap_or("dqn").to_string() + "-curve";
    let mut csv = String::from("steps,episodes,epsilon,loss,herded_mean,driven_distance_mean_m\n");
    for c in &trained.curve {
        csv.push_str(&format!("{},{},{},{},{},{}\n", c.steps, c.episodes, c.epsilon, c.loss, c.herded_mean, c.driven_distance_mean_m));
    }
    assets::write_atomic(&dir.join(format!("{stem}.csv")), csv.as_bytes())?;
    assets::write_json(&dir.join(format!("{stem}.json")), &trained.curve)?;
    plot::learning_curve(&dir, &stem, &trained.curve, &format!("DQN {:?}, {} rules", p.hidden, cfg.rules.describe()))?;
    let last = trained.curve.last().expect("the curve has its first point");
    println!(
        "wrote {} ({} rules, layers {:?}, {} steps in {} episodes): trained in {secs:.1} s = {:.0} steps/s on {} thread(s); greedy policy on the tuning games: herded {:.2}, d_sum {:.1} m\n  learning curve in {}",
        a.out.display(),
        cfg.rules.describe(),
        p.hidden,
        a.steps,
        last.episodes,
        a.steps as f64 / secs,
        a.threads,
        last.herded_mean,
        last.driven_distance_mean_m,
        dir.join(format!("{stem}.png")).display()
    );
    Ok(())
}
