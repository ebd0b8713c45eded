//! Decision core of the `decider` node: the Monte-Carlo reward lookup table of paper
//! Table I / Algorithm 2, the paper's greedy policy over it, the DQN of Algorithm 1, and
//! the rollout policy.

pub mod dqn;
pub mod lut;
pub mod policy;
pub mod registry;
pub mod search;

pub use dqn::{DqnMeta, DqnPolicy, QNet};
pub use lut::{Lut, LutAxes, LutError, LutMeta, Sampling, MAX_SAMPLES_PER_CELL};
pub use policy::{IdlePolicy, PaperLutPolicy, Policy, PolicyName, RolloutParams, RolloutPolicy, TurningRobot};
pub use registry::{PolicyAssets, PolicyOptions, PolicySpec};
pub use search::{found_probability, SearchParams, Searching};
