//! Seeded random streams. Every random draw in the project comes from a stream derived
//! from (seed, purpose, index), so results do not depend on thread scheduling or step size.

use rand::SeedableRng;

/// The project's random generator: small, fast, and portable across platforms.
pub type SimRng = rand_pcg::Pcg64Mcg;

/// Purposes of independent random streams.
#[derive(Clone, Copy, Debug)]
#[repr(u64)]
pub enum Stream {
    GroundRobot = 1,
    Sensor = 2,
    Lut = 3,
    DelayFit = 4,
    Rollout = 5,
    Scenario = 6,
    /// One element (cell and operation) of a LUT sampled on its own.
    LutElement = 7,
    /// DQN training: initial weights, exploration, minibatches.
    Dqn = 8,
    /// Wind gusts on the drone's body (the quadrotor vehicle model).
    Wind = 9,
    /// The planner's path-integral (MPPI) cruise sampling.
    Mppi = 10,
}

/// SplitMix64 finaliser: a bijective mixer used to derive stream seeds.
pub fn mix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A generator for `(seed, purpose, index)`.
pub fn stream(seed: u64, purpose: Stream, index: u64) -> SimRng {
    let a = mix64(seed ^ mix64(purpose as u64));
    let b = mix64(a ^ mix64(index.wrapping_add(0x5151)));
    let hi = mix64(b);
    SimRng::new((u128::from(hi) << 64) | u128::from(b))
}

/// A generator seeded from another one's draw (for per-sample sub-streams).
pub fn child(parent: &mut SimRng) -> SimRng {
    use rand::RngCore;
    let a = parent.next_u64();
    let b = parent.next_u64();
    SimRng::from_seed(((u128::from(a) << 64) | u128::from(b)).to_le_bytes())
}
