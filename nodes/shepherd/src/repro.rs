//! `shepherd repro`: the command line of `sim_harness::repro` (the experiments of
//! `docs/reproduction.md`), with a progress bar and the tables printed.

use anyhow::Result;
use std::path::PathBuf;

use sim_harness::repro::{self, Progress, Runner};

use crate::cli::{ReproCommand, ReproOpts};
use crate::ui::progress;

struct Bar(indicatif::ProgressBar);

impl Progress for Bar {
    fn inc(&self, n: u64) {
        self.0.inc(n);
    }
    fn finish(&self) {
        self.0.finish_and_clear();
    }
}

pub fn run(c: ReproCommand, quiet: bool) -> Result<()> {
    let runner = |o: &ReproOpts| {
        let log: Box<dyn Fn(&str)> = if quiet { Box::new(|_: &str| {}) } else { Box::new(|l: &str| eprintln!("{l}")) };
        let bar: Box<dyn Fn(u64, &str) -> Box<dyn Progress>> = Box::new(move |len, what| Box::new(Bar(progress(quiet, len, what))));
        (Runner { episodes: o.episodes, seed: o.seed, samples: o.samples, dqn: o.dqn.clone(), log, progress: bar }, o.out.clone())
    };
    let md = match c {
        ReproCommand::Readings(o) => {
            let (r, out) = runner(&o);
            repro::readings(&r, &out)?
        }
        ReproCommand::Uturn(o) => {
            let (r, out) = runner(&o);
            repro::uturn(&r, &out)?
        }
        ReproCommand::Gap(o) => {
            let (r, out) = runner(&o);
            repro::gap(&r, &out)?
        }
        ReproCommand::Cruise { flights, seed, out } => sim_harness::cruise_fig::figure(&out, flights, seed)?,
        ReproCommand::Iarc { opts, before, dqn_before } => {
            let (mut r, out): (Runner, PathBuf) = runner(&opts);
            repro::iarc(&mut r, &out, &before, (dqn_before, opts.dqn.clone()))?
        }
    };
    println!("{md}");
    Ok(())
}
