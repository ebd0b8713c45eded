//! Property tests of the plant's invariants under random setpoints.

use game_model::{PresetName, RobotStatus, TrajectorySetpoint};
use nalgebra::Vector2;
use proptest::prelude::*;
use sim_plant::World;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]

    /// Whatever the drone does: robots stay inside the arena, herded robots sit on the
    /// green edge, every robot has exactly one status, the drone respects its limits.
    #[test]
    fn world_invariants(preset in 0usize..2, seed in 0u64..10_000, targets in proptest::collection::vec((0.0..20.0f64, 0.0..20.0f64, -0.5..2.5f64), 1..12)) {
        let rules = PresetName::ALL[preset].rules();
        let size = rules.arena.size;
        let dr = rules.drone.clone();
        let mut w = World::new(rules, seed);
        let dt = 0.02;
        for (k, (x, y, z)) in targets.iter().enumerate() {
            let sp = TrajectorySetpoint { t: 0.0, position: [Some(*x), Some(*y), Some(*z)], velocity: [None, if k % 3 == 0 { Some(f64::NAN) } else { None }, None], yaw: None };
            for _ in 0..500 {
                w.step(&sp, dt);
                let v = Vector2::new(w.drone.vel.x, w.drone.vel.y).norm();
                prop_assert!(v <= dr.max_horizontal_speed + 1e-9);
                prop_assert!(w.drone.vel.z.abs() <= dr.max_vertical_speed + dr.max_acceleration * dt + 1e-9);
                prop_assert!(w.drone.pos.z >= 0.0 && w.drone.pos.z <= dr.max_altitude);
            }
        }
        let s = w.score();
        let active = w.robots.iter().filter(|r| r.status == RobotStatus::Active).count() as u32;
        prop_assert_eq!(s.herded + s.lost + s.stalled + active, w.robots.len() as u32);
        for r in &w.robots {
            prop_assert!(r.pos.x >= 0.0 && r.pos.x <= size && r.pos.y >= 0.0 && r.pos.y <= size);
            if r.status == RobotStatus::Herded {
                prop_assert_eq!(r.pos.y, 0.0);
            }
        }
    }
}
