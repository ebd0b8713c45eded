//! One camera frame (issue 20's sensor-model time per frame): the default downward camera
//! at 2 m over the iarc arena's centre, with the 10 targets and 4 obstacle robots of a
//! game's start in and around its view, with and without false positives.

use criterion::{criterion_group, criterion_main, Criterion};
use game_model::Rules;
use nalgebra::{UnitQuaternion, Vector3};
use sim_plant::camera::{CameraParams, CameraSensor, DetectionClass, Seen};
use sim_plant::World;

fn bench(c: &mut Criterion) {
    let rules = Rules::iarc();
    let world = World::new(rules.clone(), 1);
    let truth = world.truth();
    let mut seen: Vec<Seen> = truth.robots.iter().map(|r| Seen { pos: r.pos, class: DetectionClass::Target }).collect();
    seen.extend(truth.obstacles.iter().map(|o| Seen { pos: o.pos, class: DetectionClass::Obstacle }));
    let drone = Vector3::new(10.0, 10.0, 2.0);
    let att = UnitQuaternion::from_euler_angles(0.05, -0.1, 0.3);
    let mut g = c.benchmark_group("camera_frame");
    for fp in [0.0, 0.5] {
        let mut cam = CameraSensor::new(CameraParams { false_positives: fp, ..CameraParams::default() }, 1);
        let mut t = 0.0;
        g.bench_function(format!("14 robots, {fp} false positives per frame"), |b| {
            b.iter(|| {
                t += 0.1;
                cam.observe(&rules, t, &drone, &att, &seen).len()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
