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
    // Issue 19: the iarc game's rollout policy with each vehicle model and cruise.
    for (vehicle, cruise) in [(sim_plant::VehicleModelName::Quadrotor, trajectory_planner::CruiseMode::Field), (sim_plant::VehicleModelName::Point, trajectory_planner::CruiseMode::Mppi), (sim_plant::VehicleModelName::Quadrotor, trajectory_planner::CruiseMode::Mppi)] {
        let mut cfg = LoopConfig::new(PresetName::Iarc.rules());
        cfg.nodes.sim_plant.vehicle_model = vehicle;
        cfg.nodes.trajectory_planner.planner.cruise = cruise;
        let (file, _) = assets::fit_predictor(&cfg, 200, 1);
        let spec = PolicySpec::Rollout { predictor: file.predictor.clone(), params: RolloutParams::default() };
        g.bench_function(format!("iarc: rollout, {vehicle:?} vehicle, {cruise:?} cruise"), |b| b.iter(|| run_episode(&cfg, 1, &spec, None).unwrap()));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
