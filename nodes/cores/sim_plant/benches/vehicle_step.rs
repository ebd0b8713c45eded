//! One control step (20 ms of game time) of the iarc world with each vehicle model, the drone
//! cruising between two points (the plant's cost per step; the quadrotor integrates 10 inner
//! steps of 2 ms with RK4 and runs its controller at each).

use criterion::{criterion_group, criterion_main, Criterion};
use game_model::{Rules, TrajectorySetpoint};
use nalgebra::Vector3;
use sim_plant::{QuadrotorParams, VehicleModelName, World};

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_step_20ms");
    for model in [VehicleModelName::Point, VehicleModelName::Quadrotor] {
        let mut world = World::new(Rules::iarc(), 1).with_vehicle(model.instantiate(&QuadrotorParams::x500(), 1));
        let a = TrajectorySetpoint::hold(0.0, Vector3::new(4.0, 4.0, 1.6));
        let b = TrajectorySetpoint::hold(0.0, Vector3::new(16.0, 12.0, 1.6));
        let mut k = 0u64;
        g.bench_function(format!("{model:?}"), |bch| {
            bch.iter(|| {
                k += 1;
                let sp = if (k / 400) % 2 == 0 { &a } else { &b };
                world.step(sp, 0.02).len()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
