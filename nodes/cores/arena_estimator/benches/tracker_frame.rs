//! The anonymous tracker's time per camera frame (issue 20's figure) at 10 and 30
//! detections: that many robots, spread over a 12 x 10 m footprint and all driving, each
//! detected every frame with 5 cm noise (a frame every 0.2 s, the iarc sensor rate), the
//! tracks in steady state (confirmed before the timing starts). One iteration is 90 frames
//! (18 s of game, before the timer's reversal); criterion reports per frame.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use game_model::{CameraFootprint, CameraFrame, Detection, DetectionClass, Rules};
use nalgebra::Vector2;
use rand::{Rng, SeedableRng};

use arena_estimator::{ArenaEstimator, EstimatorParams};

const FRAMES: usize = 90;

fn frames(rules: &Rules, n: usize, seed: u64) -> Vec<CameraFrame> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    // A grid of robots 1.7 m apart, every other row driving the other way.
    let cols = 6;
    let starts: Vec<(Vector2<f64>, f64)> = (0..n).map(|i| (Vector2::new(4.0 + 1.7 * (i % cols) as f64 * 0.5, 3.0 + 1.7 * (i / cols) as f64 * 0.6), if (i / cols) % 2 == 0 { 0.0 } else { std::f64::consts::PI })).collect();
    let view = CameraFootprint { corners: [Vector2::new(1.0, 1.0), Vector2::new(13.0, 1.0), Vector2::new(13.0, 11.0), Vector2::new(1.0, 11.0)] };
    (0..FRAMES + 10)
        .map(|k| {
            let t = 1.0 + 0.2 * k as f64;
            let detections = starts
                .iter()
                .map(|(p, h)| {
                    let at = p + Vector2::new(h.cos(), h.sin()) * rules.robots.speed * (t - 1.0) + Vector2::new(rng.gen_range(-0.05..0.05), rng.gen_range(-0.05..0.05));
                    Detection { t, pos: at, class: DetectionClass::Target, camera: 0, sigma: 0.05 }
                })
                .collect();
            CameraFrame { t, detections, footprints: vec![view] }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("tracker_frame");
    for n in [10usize, 30] {
        let mut rules = Rules::iarc();
        rules.robots.count = n;
        rules.robots.noise_max_heading_change = 0.0;
        let fs = frames(&rules, n, 7);
        // Steady state: the first ten frames confirm the tracks.
        let mut warm = ArenaEstimator::anonymous(rules.clone(), EstimatorParams::default());
        for f in &fs[..10] {
            warm.on_camera_frame(f).unwrap();
        }
        g.throughput(Throughput::Elements(FRAMES as u64));
        g.bench_function(format!("{n} detections per frame"), |b| {
            b.iter_batched(
                || warm.clone(),
                |mut est| {
                    for f in &fs[10..] {
                        est.on_camera_frame(f).unwrap();
                    }
                    est.estimate(fs[FRAMES + 9].t).robots.len()
                },
                BatchSize::SmallInput,
            )
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
