//! Cost of the exact ground-robot integrator: one LUT sample's worth of motion
//! (t_a + 2T of game time) and one control step.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use game_model::rng::{stream, Stream};
use game_model::{action_rewards, GroundRobot, PresetName};
use nalgebra::Vector2;

fn bench(c: &mut Criterion) {
    for preset in PresetName::ALL {
        let rules = preset.rules();
        let rr = rules.robots.clone();
        let robot = GroundRobot::natural(0, Vector2::zeros(), 1.0, 27.0, &rr, stream(1, Stream::GroundRobot, 0));
        c.bench_function(&format!("{preset}: one LUT sample, action_rewards (eqs. 16-17), delays 6 s"), |b| {
            b.iter(|| action_rewards(black_box(&robot), &rr, 27.0, [6.0; 3]))
        });
        c.bench_function(&format!("{preset}: advance one 20 ms control step"), |b| {
            let mut r = robot.clone();
            let mut t = 27.0;
            b.iter(|| {
                r.advance(&rr, t, t + 0.02);
                t += 0.02;
            })
        });
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
