//! LUT build throughput (Table I, Algorithm 2): samples per second on all cores.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use game_model::{ActionDelayPredictor, PresetName};
use policies::{Lut, LutAxes};

fn bench(c: &mut Criterion) {
    let predictor = ActionDelayPredictor { cruise_intercept_s: 0.5, cruise_s_per_m: 0.34, track_s: 0.8, approach_head_s: 2.2, approach_top_s: 1.3, detour_clearance_m: 0.0, detour_s_per_m: 0.0 };
    let mut g = c.benchmark_group("lut_build");
    g.sample_size(10);
    for preset in PresetName::ALL {
        let rules = preset.rules();
        let m = 60;
        g.throughput(Throughput::Elements((LutAxes::table_i(&rules).cells() * m) as u64));
        g.bench_function(format!("{preset}: M = {m}, {} threads", rayon::current_num_threads()), |b| b.iter(|| Lut::build(&rules, &predictor, m, 1, &|_| {}).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
