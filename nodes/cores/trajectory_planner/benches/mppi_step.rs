//! One MPPI cruise step (a control step's planning) on the iarc rules with the four obstacle
//! robots, at the default budget (128 samples x 20 steps of 0.1 s) and at twice each.

use criterion::{criterion_group, criterion_main, Criterion};
use game_model::{obstacle, ObstacleRobot, Rules};
use nalgebra::{Vector2, Vector3};
use trajectory_planner::mppi::{CruiseProblem, Mppi, MppiParams};

fn bench(c: &mut Criterion) {
    let rules = Rules::iarc();
    let obstacles: Vec<Vector2<f64>> = ObstacleRobot::start_all(&rules.obstacles).iter().map(|o| obstacle::position_at_angle(&rules.obstacles, &rules.arena, o.angle)).collect();
    let mut g = c.benchmark_group("mppi_step");
    for (samples, horizon_s) in [(128, 2.0), (256, 2.0), (128, 4.0)] {
        let p = MppiParams { samples, horizon_s, ..MppiParams::default() };
        let mut m = Mppi::default();
        let goal = |_: f64| Vector2::new(15.0, 9.0);
        let prob = CruiseProblem { pos: Vector3::new(3.0, 11.0, 1.6), vel: Vector3::new(1.0, 0.0, 0.0), goal: &goal, obstacles: &obstacles, cruise_altitude: 1.6, cruise_speed: 3.0, safety_radius: 1.0 };
        let mut step = 0u64;
        g.bench_function(format!("{samples} samples x {} steps", p.steps()), |b| {
            b.iter(|| {
                step += 1;
                m.step(&rules, &p, &prob, step).command
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
