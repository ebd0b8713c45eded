//! Property tests of the ground-robot model's invariants.

use game_model::rng::{stream, Stream};
use game_model::{periodic_mean_state, wrap_pi, GroundRobot, PresetName, Rules};
use nalgebra::Vector2;
use proptest::prelude::*;

fn rules(preset: u8) -> Rules {
    if preset == 0 {
        Rules::paper()
    } else {
        Rules::iarc()
    }
}

fn robot(r: &Rules, heading: f64, t: f64, seed: u64) -> GroundRobot {
    GroundRobot::natural(0, Vector2::new(10.0, 10.0), heading, t, &r.robots, stream(seed, Stream::GroundRobot, 0))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Advancing in one step or in two gives the same motion: the plant's control-rate
    /// steps and the LUT's long advances integrate the same trajectory.
    #[test]
    fn advance_is_step_size_independent(preset in 0u8..2, heading in 0.0..std::f64::consts::TAU, t0 in 0.0..100.0f64, d1 in 0.0..30.0f64, d2 in 0.0..30.0f64, seed in 0u64..1000) {
        let r = rules(preset);
        let mut a = robot(&r, heading, t0, seed);
        let mut b = a.clone();
        let ia = a.advance(&r.robots, t0, t0 + d1 + d2);
        let mut ib = b.advance(&r.robots, t0, t0 + d1);
        ib.add(&b.advance(&r.robots, t0 + d1, t0 + d1 + d2));
        prop_assert!((a.pos - b.pos).norm() < 1e-9);
        prop_assert!(wrap_pi(a.heading() - b.heading()).abs() < 1e-9);
        prop_assert!((ia.position - ib.position).norm() < 1e-7);
        prop_assert!((ia.duration - ib.duration).abs() < 1e-9);
        prop_assert_eq!(a.turns.rotations().len(), b.turns.rotations().len());
    }

    /// Speed never exceeds v0 (eq. 7) and t_turn counts down at rate 1 while turning.
    #[test]
    fn speed_bound_and_countdown(preset in 0u8..2, heading in 0.0..std::f64::consts::TAU, t0 in 20.0..100.0f64, dt in 0.001..3.0f64, seed in 0u64..1000) {
        let r = rules(preset);
        let mut a = robot(&r, heading, t0, seed);
        let before = a.pos;
        let t_turn = a.turns.t_turn();
        let next = a.next_reversal();
        a.advance(&r.robots, t0, t0 + dt);
        prop_assert!((a.pos - before).norm() <= r.robots.speed * dt + 1e-12);
        if t0 + dt < next {
            let expected = (t_turn - dt).max(0.0);
            prop_assert!((a.turns.t_turn() - expected).abs() < 1e-9, "t_turn {} expected {}", a.turns.t_turn(), expected);
        }
    }

    /// Eq. 11 without noise: with no action the periodic mean state does not move.
    #[test]
    fn periodic_mean_state_is_invariant_without_action(preset in 0u8..2, heading in 0.0..std::f64::consts::TAU, t0 in 0.0..100.0f64, dt in 0.0..60.0f64) {
        let mut r = rules(preset);
        r.robots.noise_max_heading_change = 0.0;
        // Only a strictly periodic timer (eq. 1) makes the mean invariant: the firmware's
        // per-robot reversal waits out noise bursts and drifts.
        r.robots.timers = game_model::rules::Timers::Global;
        let mut a = robot(&r, heading, t0, 1);
        let s0 = periodic_mean_state(&a, &r.robots, t0);
        a.advance(&r.robots, t0, t0 + dt);
        let s1 = periodic_mean_state(&a, &r.robots, t0 + dt);
        // The robot starts in its natural state only from the first reversal on.
        if t0 >= r.robots.reversal_interval {
            prop_assert!((s0.position() - s1.position()).norm() < 1e-8, "{:?} vs {:?}", s0, s1);
        }
    }

    /// The heading noise is zero-mean: over many seeds the mean heading change is ~0.
    #[test]
    fn heading_noise_is_bounded_per_burst(preset in 0u8..2, seed in 0u64..1000) {
        let r = rules(preset);
        let rr = &r.robots;
        // Between reversals, one noise burst changes the heading by at most the bound.
        let mut a = robot(&r, 1.0, 20.0 + rr.reversal_duration, seed);
        let h0 = a.heading();
        let t0 = 20.0 + rr.reversal_duration;
        let t1 = (t0 + rr.noise_interval).min(39.9);
        a.advance(rr, t0, t1);
        let bursts = ((t1 - t0) / rr.noise_interval).ceil() + 1.0;
        prop_assert!(wrap_pi(a.heading() - h0).abs() <= bursts * rr.noise_max_heading_change + 1e-9);
    }
}

#[test]
fn heading_noise_is_zero_mean() {
    for preset in PresetName::ALL {
        let r = preset.rules();
        let rr = &r.robots;
        let n = 4000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for seed in 0..n {
            let t0 = 20.0 + rr.reversal_duration;
            let mut a = robot(&r, 1.0, t0, seed);
            let h0 = a.heading();
            a.advance(rr, t0, 39.9);
            let d = wrap_pi(a.heading() - h0);
            sum += d;
            sq += d * d;
        }
        let mean = sum / n as f64;
        assert!(mean.abs() < 0.01, "{preset}: mean heading drift {mean} rad");
        // ...and there is noise: the several bursts of a period spread the heading by a good
        // part of one burst's bound (zero noise would pass the test above).
        let std = (sq / n as f64 - mean * mean).sqrt();
        assert!(std > 0.3 * rr.noise_max_heading_change, "{preset}: heading spread {std} rad, one burst's bound {}", rr.noise_max_heading_change);
    }
}
