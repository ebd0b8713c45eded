//! One 600 s game of the node set's steppers in process, per policy (times real time = 600 s /
//! the reported time).

use criterion::{criterion_group, criterion_main, Criterion};
use game_model::PresetName;
use policies::{Lut, RolloutParams};
use pipeline::decider::PolicySpec;
use sim_harness::{assets, run_episode, LoopConfig};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("episode_600s");
    g.sample_size(10);
    for preset in PresetName::ALL {
        let cfg = LoopConfig::new(preset.rules());
        let (file, _) = assets::fit_predictor(&cfg, 200, 1);
        let lut = Lut::build(&cfg.rules, &file.predictor, 200, 1, &|_| {}).unwrap();
        for spec in [PolicySpec::PaperLut(lut, Default::default()), PolicySpec::Rollout { predictor: file.predictor.clone(), params: RolloutParams::default() }] {
            g.bench_function(format!("{preset}: {}", spec.name()), |b| {
                b.iter(|| run_episode(&cfg, 1, &spec, None).unwrap())
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
