//! The paper's second approach (Sec. V, Algorithm 1, Fig. 6): a deep Q-network over the
//! whole arena. State (eq. 14): the drone's position, every robot's position and heading,
//! and the time in the reversal period, 3 + 3 n numbers (33 for ten robots). Actions:
//! (target, operation) for every robot and both operations, and "wait". The network is a
//! stack of fully connected ReLU layers (the paper's [4096, 2048, 1024, 512, 256], or a
//! smaller one) with one Q value per action out.
//!
//! Built on candle (CPU): small, with safetensors as its native weight format and no
//! runtime to install; the weights are initialised here from the project's seeded
//! streams, so a training run is reproducible on one thread. Files are read and written
//! as bytes: the callers own the files.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use rand::Rng;
use serde::{Deserialize, Serialize};

use game_model::interfaces::{horizontal, ArenaEstimate, Decision};
use game_model::rng::SimRng;
use game_model::{Action, ActionDelayPredictor, PresetName, RobotStatus, Rules};

use crate::policy::{Policy, PolicyName};

pub const DQN_FORMAT: &str = "shepherd-dqn-v1";
/// The paper's value network (Sec. VII-A).
pub const PAPER_LAYERS: [usize; 5] = [4096, 2048, 1024, 512, 256];
/// The default: trains on two cores in minutes.
pub const DEFAULT_LAYERS: [usize; 2] = [256, 256];

/// What a weights file was trained for; kept in its safetensors metadata.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DqnMeta {
    pub format: String,
    pub preset: PresetName,
    pub rules_fingerprint: String,
    /// The action-delay predictor the rewards were computed over (eq. 16), also the one the
    /// policy reports its decisions' delays with.
    pub predictor: ActionDelayPredictor,
    pub hidden: Vec<usize>,
    pub robots: usize,
    pub steps: u64,
    pub seed: u64,
    pub gamma: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum DqnError {
    #[error("is not a safetensors file: {0}")]
    Format(String),
    #[error("has no '{DQN_FORMAT}' metadata (not a shepherd DQN weights file)")]
    NoMeta,
    #[error("has bad metadata: {0}")]
    Meta(String),
    #[error("was trained for the '{file_preset}' rules (fingerprint {file_fp}), not for the '{preset}' rules in use (fingerprint {fp}); train one with `shepherd dqn train --preset {preset}` and the same --rules/--set")]
    RulesMismatch { file_preset: PresetName, file_fp: String, preset: PresetName, fp: String },
    #[error("is damaged: {0}")]
    Damaged(String),
    #[error("layers {hidden:?} make more than {MAX_PARAMETERS} weights and biases (the cap on a network's size)")]
    TooLarge { hidden: Vec<usize> },
    #[error("network: {0}")]
    Candle(#[from] candle_core::Error),
}

/// The most weights and biases a network may have (64 MB of f32; the paper's 4096,2048,
/// 1024,512,256 network has 11 M at 10 robots): `--layers 65536,65536`
/// asked for 17 GB.
pub const MAX_PARAMETERS: usize = 16_000_000;

/// The largest magnitude a weight or bias of a trained network is taken to have: a file
/// with larger ones (flipped exponents: finite, 1e38) is damaged, not trained.
pub const MAX_WEIGHT: f32 = 1e4;

/// Weights and biases of a network with these layer sizes; `None` past `MAX_PARAMETERS`.
pub fn parameter_count(inputs: usize, hidden: &[usize], outputs: usize) -> Option<usize> {
    let mut sizes = vec![inputs];
    sizes.extend_from_slice(hidden);
    sizes.push(outputs);
    let mut total = 0usize;
    for w in sizes.windows(2) {
        total = total.checked_add(w[0].checked_mul(w[1])?.checked_add(w[1])?)?;
    }
    (total <= MAX_PARAMETERS).then_some(total)
}

/// Inputs of the network for `n` robots (eq. 14).
pub fn state_dim(n: usize) -> usize {
    3 + 3 * n
}

/// Outputs: head and top touch on each robot, then "wait".
pub fn action_count(n: usize) -> usize {
    2 * n + 1
}

/// The (target, operation) of output `k`; `None` for "wait".
pub fn action_of(k: usize, n: usize) -> Option<(u32, Action)> {
    (k < 2 * n).then_some(((k / 2) as u32, if k.is_multiple_of(2) { Action::Head } else { Action::Top }))
}

/// The outputs that can be taken now: actions on robots still driving, and "wait".
pub fn valid_actions(arena: &ArenaEstimate, n: usize) -> Vec<bool> {
    let mut v = vec![false; action_count(n)];
    for r in &arena.robots {
        let i = r.id as usize;
        if i < n && r.status == RobotStatus::Active {
            v[2 * i] = true;
            v[2 * i + 1] = true;
        }
    }
    v[2 * n] = true;
    v
}

/// Eq. 14, scaled to about [0, 1]: (x_g, y_g, x_1, y_1, theta_1, ..., t mod Delta).
/// A robot the estimate lacks reads as herded (y = 0).
pub fn encode(arena: &ArenaEstimate, rules: &Rules) -> Vec<f32> {
    let n = rules.robots.count;
    let size = rules.arena.size;
    let mut s = vec![0.0f32; state_dim(n)];
    let d = horizontal(&arena.drone.pos);
    s[0] = (d.x / size) as f32;
    s[1] = (d.y / size) as f32;
    for r in &arena.robots {
        let i = r.id as usize;
        if i >= n {
            continue;
        }
        let y = if r.status == RobotStatus::Herded { 0.0 } else { r.pos.y };
        s[2 + 3 * i] = (r.pos.x / size) as f32;
        s[3 + 3 * i] = (y / size) as f32;
        s[4 + 3 * i] = (game_model::wrap_2pi(r.heading) / std::f64::consts::TAU) as f32;
    }
    s[2 + 3 * n] = (rules.time_in_period(arena.t) / rules.robots.reversal_interval) as f32;
    s
}

/// A fully connected ReLU network.
#[derive(Clone)]
pub struct QNet {
    /// (weight [out, in], bias [out]) per layer.
    layers: Vec<(Var, Var)>,
}

impl QNet {
    /// A new network with `hidden` layers, initialised (He-uniform weights, zero biases)
    /// from `rng`.
    pub fn new(inputs: usize, hidden: &[usize], outputs: usize, rng: &mut SimRng) -> Result<QNet, DqnError> {
        if parameter_count(inputs, hidden, outputs).is_none() {
            return Err(DqnError::TooLarge { hidden: hidden.to_vec() });
        }
        let dev = Device::Cpu;
        let mut sizes = vec![inputs];
        sizes.extend_from_slice(hidden);
        sizes.push(outputs);
        let mut layers = Vec::new();
        for w in sizes.windows(2) {
            let (fan_in, fan_out) = (w[0], w[1]);
            let bound = (6.0 / fan_in as f64).sqrt();
            let weights: Vec<f32> = (0..fan_in * fan_out).map(|_| rng.gen_range(-bound..bound) as f32).collect();
            layers.push((Var::from_tensor(&Tensor::from_vec(weights, (fan_out, fan_in), &dev)?)?, Var::from_tensor(&Tensor::zeros(fan_out, DType::F32, &dev)?)?));
        }
        Ok(QNet { layers })
    }

    /// Q values of a batch of states [batch, inputs] -> [batch, outputs].
    pub fn forward(&self, x: &Tensor) -> Result<Tensor, DqnError> {
        let mut h = x.clone();
        for (k, (w, b)) in self.layers.iter().enumerate() {
            h = h.matmul(&w.as_tensor().t()?)?.broadcast_add(b.as_tensor())?;
            if k + 1 < self.layers.len() {
                h = h.relu()?;
            }
        }
        Ok(h)
    }

    /// Q values of one state.
    pub fn q_values(&self, state: &[f32]) -> Result<Vec<f32>, DqnError> {
        let x = Tensor::from_slice(state, (1, state.len()), &Device::Cpu)?;
        Ok(self.forward(&x)?.squeeze(0)?.to_vec1::<f32>()?)
    }

    pub fn vars(&self) -> Vec<Var> {
        self.layers.iter().flat_map(|(w, b)| [w.clone(), b.clone()]).collect()
    }

    /// A copy with its own weights (the target network).
    pub fn duplicate(&self) -> Result<QNet, DqnError> {
        let mut layers = Vec::new();
        for (w, b) in &self.layers {
            layers.push((Var::from_tensor(&w.as_tensor().copy()?)?, Var::from_tensor(&b.as_tensor().copy()?)?));
        }
        Ok(QNet { layers })
    }

    /// Sets these weights to `other`'s.
    pub fn copy_from(&self, other: &QNet) -> Result<(), DqnError> {
        for ((w, b), (ow, ob)) in self.layers.iter().zip(&other.layers) {
            w.set(ow.as_tensor())?;
            b.set(ob.as_tensor())?;
        }
        Ok(())
    }

    /// The weights and `meta` as the bytes of a safetensors file.
    pub fn to_safetensors(&self, meta: &DqnMeta) -> Result<Vec<u8>, DqnError> {
        let mut data: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        for (k, (w, b)) in self.layers.iter().enumerate() {
            for (name, t) in [("weight", w.as_tensor()), ("bias", b.as_tensor())] {
                let v: Vec<f32> = t.flatten_all()?.to_vec1()?;
                data.push((format!("layers.{k}.{name}"), t.dims().to_vec(), v.iter().flat_map(|x| x.to_le_bytes()).collect()));
            }
        }
        let views: Vec<(String, safetensors::tensor::TensorView<'_>)> = data
            .iter()
            .map(|(name, shape, bytes)| Ok((name.clone(), safetensors::tensor::TensorView::new(safetensors::Dtype::F32, shape.clone(), bytes).map_err(|e| DqnError::Format(e.to_string()))?)))
            .collect::<Result<_, DqnError>>()?;
        let mut info = HashMap::new();
        info.insert("shepherd".to_string(), serde_json::to_string(meta).expect("meta serialises"));
        safetensors::serialize(views, Some(info)).map_err(|e| DqnError::Format(e.to_string()))
    }

    /// Reads a weights file's bytes and checks that it was trained for `rules`.
    pub fn from_safetensors(bytes: &[u8], rules: &Rules) -> Result<(QNet, DqnMeta), DqnError> {
        let (_, header) = safetensors::SafeTensors::read_metadata(bytes).map_err(|e| DqnError::Format(e.to_string()))?;
        let text = header.metadata().as_ref().and_then(|m| m.get("shepherd")).ok_or(DqnError::NoMeta)?;
        let meta: DqnMeta = serde_json::from_str(text).map_err(|e| DqnError::Meta(e.to_string()))?;
        if meta.format != DQN_FORMAT {
            return Err(DqnError::Meta(format!("format '{}', expected '{DQN_FORMAT}'", meta.format)));
        }
        if meta.rules_fingerprint != rules.fingerprint() || meta.preset != rules.preset {
            return Err(DqnError::RulesMismatch { file_preset: meta.preset, file_fp: meta.rules_fingerprint, preset: rules.preset, fp: rules.fingerprint() });
        }
        if meta.robots != rules.robots.count {
            return Err(DqnError::Damaged(format!("trained for {} robots, the rules have {}", meta.robots, rules.robots.count)));
        }
        meta.predictor.validate(rules).map_err(|e| DqnError::Damaged(e.to_string()))?;
        if parameter_count(state_dim(meta.robots), &meta.hidden, action_count(meta.robots)).is_none() {
            return Err(DqnError::TooLarge { hidden: meta.hidden.clone() });
        }
        let st = safetensors::SafeTensors::deserialize(bytes).map_err(|e| DqnError::Format(e.to_string()))?;
        let mut sizes = vec![state_dim(meta.robots)];
        sizes.extend_from_slice(&meta.hidden);
        sizes.push(action_count(meta.robots));
        let dev = Device::Cpu;
        let mut layers = Vec::new();
        for (k, w) in sizes.windows(2).enumerate() {
            let (fan_in, fan_out) = (w[0], w[1]);
            let read = |name: &str, shape: Vec<usize>| -> Result<Var, DqnError> {
                let full = format!("layers.{k}.{name}");
                let view = st.tensor(&full).map_err(|_| DqnError::Damaged(format!("no tensor {full}")))?;
                if view.dtype() != safetensors::Dtype::F32 || view.shape() != shape.as_slice() {
                    return Err(DqnError::Damaged(format!("{full} is {:?} {:?}, expected F32 {shape:?}", view.dtype(), view.shape())));
                }
                let v: Vec<f32> = view.data().chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
                if let Some(bad) = v.iter().position(|x| !x.is_finite()) {
                    return Err(DqnError::Damaged(format!("{full}[{bad}] is not finite")));
                }
                if let Some(bad) = v.iter().position(|x| x.abs() > MAX_WEIGHT) {
                    return Err(DqnError::Damaged(format!("{full}[{bad}] = {:e} is beyond the +-{MAX_WEIGHT:e} a trained weight stays within", v[bad])));
                }
                Ok(Var::from_tensor(&Tensor::from_vec(v, shape, &dev)?)?)
            };
            let weight = read("weight", vec![fan_out, fan_in])?;
            let bias = read("bias", vec![fan_out])?;
            layers.push((weight, bias));
        }
        Ok((QNet { layers }, meta))
    }
}

/// The greedy choice of `q` among the `valid` outputs (ties: the lowest index).
pub fn greedy(q: &[f32], valid: &[bool]) -> usize {
    let mut best = valid.len() - 1;
    let mut best_q = f32::NEG_INFINITY;
    for (k, (&v, &ok)) in q.iter().zip(valid).enumerate() {
        if ok && v > best_q {
            best_q = v;
            best = k;
        }
    }
    best
}

/// The DQN as a decision policy: the greedy action of the trained network (Alg. 1 in
/// inference), its delay from the predictor the network was trained with.
pub struct DqnPolicy {
    net: QNet,
    meta: DqnMeta,
    rules: Rules,
    /// Found radius of [`Policy::set_belief`].
    belief: Option<f64>,
}

impl DqnPolicy {
    pub fn new(net: QNet, meta: DqnMeta, rules: Rules) -> DqnPolicy {
        DqnPolicy { net, meta, rules, belief: None }
    }
    pub fn meta(&self) -> &DqnMeta {
        &self.meta
    }
}

impl Policy for DqnPolicy {
    fn name(&self) -> PolicyName {
        PolicyName::Dqn
    }

    fn decide(&mut self, arena: &ArenaEstimate) -> Decision {
        let n = self.rules.robots.count;
        // Track ids (an anonymous sensor's) are not robot numbers: the tracks take the
        // network's robot slots in id order, the rest of the slots reading as herded.
        if arena.robots.iter().any(|r| r.id as usize >= n) {
            let mut slotted = arena.clone();
            slotted.robots.sort_by_key(|r| r.id);
            slotted.robots.truncate(n);
            let ids: Vec<u32> = slotted.robots.iter().map(|r| r.id).collect();
            for (slot, r) in slotted.robots.iter_mut().enumerate() {
                r.id = slot as u32;
            }
            let d = self.decide(&slotted);
            return Decision { target: d.target.map(|slot| ids[slot as usize]), ..d };
        }
        let state = encode(arena, &self.rules);
        let Ok(mut q) = self.net.q_values(&state) else { return Decision::wait(arena.t) };
        if let Some(radius) = self.belief {
            // Not found, an action does what waiting does.
            let wait = q[2 * n];
            for (k, qk) in q.iter_mut().enumerate().take(2 * n) {
                let Some((id, action)) = action_of(k, n) else { continue };
                if let Some(r) = arena.robot(id) {
                    let p = crate::search::found_probability(&self.rules, r, self.meta.predictor.predict_in(&self.rules, arena, r, action), radius) as f32;
                    *qk = p * *qk + (1.0 - p) * wait;
                }
            }
        }
        let k = greedy(&q, &valid_actions(arena, n));
        match action_of(k, n) {
            Some((target, action)) => {
                let delay = arena.robot(target).map_or(self.meta.predictor.predict(0.0, action), |r| self.meta.predictor.predict_in(&self.rules, arena, r, action));
                Decision::act(arena.t, target, action, delay, f64::from(q[k]))
            }
            None => Decision { expected_reward: f64::from(q[k]), ..Decision::wait(arena.t) },
        }
    }

    fn set_belief(&mut self, radius: Option<f64>) {
        self.belief = radius;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::interfaces::{DroneState, RobotEstimate};
    use game_model::rng::{stream, Stream};
    use nalgebra::{Vector2, Vector3};

    fn predictor() -> ActionDelayPredictor {
        ActionDelayPredictor { cruise_intercept_s: 1.0, cruise_s_per_m: 0.4, track_s: 1.5, approach_head_s: 2.5, approach_top_s: 2.0, detour_clearance_m: 0.0, detour_s_per_m: 0.0 }
    }

    fn meta(rules: &Rules, hidden: &[usize]) -> DqnMeta {
        DqnMeta { format: DQN_FORMAT.into(), preset: rules.preset, rules_fingerprint: rules.fingerprint(), predictor: predictor(), hidden: hidden.to_vec(), robots: rules.robots.count, steps: 0, seed: 1, gamma: 0.9 }
    }

    fn arena(rules: &Rules) -> ArenaEstimate {
        let robots = (0..rules.robots.count as u32)
            .map(|i| RobotEstimate { id: i, pos: Vector2::new(1.0 + i as f64, 2.0 * i as f64), heading: 0.5 * i as f64, turning: false, turn_remaining: 0.0, time_in_period: 0.0, time_in_period_sigma: 0.0, status: if i == 3 { RobotStatus::Herded } else { RobotStatus::Active }, last_seen: 0.0, position_covariance: [0.0; 3], heading_sigma: 0.0 })
            .collect();
        ArenaEstimate { t: 25.0, robots, obstacles: vec![], drone: DroneState { t: 25.0, pos: Vector3::new(4.0, 6.0, 1.0), vel: Vector3::zeros(), yaw: 0.0 } }
    }

    #[test]
    fn the_state_is_eq_14() {
        let rules = Rules::paper();
        let a = arena(&rules);
        let s = encode(&a, &rules);
        assert_eq!(s.len(), 33, "2 + 3 x 10 + 1 (eq. 14)");
        assert_eq!((s[0], s[1]), (0.2, 0.3), "drone x, y over 20 m");
        // Robot 2: (3, 4) heading 1 rad.
        assert!((s[2 + 6] - 0.15).abs() < 1e-6 && (s[3 + 6] - 0.2).abs() < 1e-6 && (s[4 + 6] - (1.0 / std::f64::consts::TAU) as f32).abs() < 1e-6);
        assert_eq!(s[3 + 9], 0.0, "a herded robot reads y = 0");
        assert!((s[32] - 0.25).abs() < 1e-6, "t mod Delta = 5 s of 20 s");
        let valid = valid_actions(&a, 10);
        assert_eq!(valid.len(), 21);
        assert!(!valid[6] && !valid[7] && valid[20] && valid[0], "no action on the herded robot; wait is always allowed");
        assert_eq!(action_of(7, 10), Some((3, Action::Top)));
        assert_eq!(action_of(20, 10), None);
    }

    /// A robot herded, lost through another edge or stalled for good is out of play: no
    /// action on it is valid, whatever its status, and "wait" always is.
    #[test]
    fn only_robots_in_play_can_be_targeted() {
        let rules = Rules::paper();
        let mut a = arena(&rules);
        let out = [(3, RobotStatus::Herded), (4, RobotStatus::Lost), (5, RobotStatus::Stalled)];
        for (i, st) in out {
            a.robots[i].status = st;
        }
        let valid = valid_actions(&a, 10);
        for i in 0..10 {
            let in_play = !out.iter().any(|(j, _)| *j == i);
            assert_eq!((valid[2 * i], valid[2 * i + 1]), (in_play, in_play), "robot {i}");
        }
        assert!(valid[20]);
    }

    #[test]
    fn weights_round_trip_and_other_rules_or_damage_are_refused() {
        let rules = Rules::paper();
        let net = QNet::new(33, &[16, 8], 21, &mut stream(1, Stream::Dqn, 0)).unwrap();
        let bytes = net.to_safetensors(&meta(&rules, &[16, 8])).unwrap();
        let (back, m) = QNet::from_safetensors(&bytes, &rules).unwrap();
        let s = encode(&arena(&rules), &rules);
        assert_eq!(net.q_values(&s).unwrap(), back.q_values(&s).unwrap());
        assert_eq!(m, meta(&rules, &[16, 8]));
        // Read by the independent safetensors reader: the tensors are named and shaped.
        let st = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        assert_eq!(st.tensor("layers.0.weight").unwrap().shape(), &[16, 33]);
        assert_eq!(st.tensor("layers.2.bias").unwrap().shape(), &[21]);
        let e = QNet::from_safetensors(&bytes, &Rules::iarc()).err().unwrap().to_string();
        assert!(e.contains("trained for the 'paper' rules"), "{e}");
        assert!(QNet::from_safetensors(&bytes[..bytes.len() / 2], &rules).is_err(), "truncated");
        assert!(QNet::from_safetensors(b"not a file", &rules).is_err());
        // A NaN weight is refused, named.
        let mut bad = bytes.clone();
        let n = bad.len();
        bad[n - 4..].copy_from_slice(&f32::NAN.to_le_bytes());
        let e = QNet::from_safetensors(&bad, &rules).err().unwrap().to_string();
        assert!(e.contains("not finite"), "{e}");
        // So is a finite but absurd one (an exponent flipped: 1e38).
        bad[n - 4..].copy_from_slice(&1e38f32.to_le_bytes());
        let e = QNet::from_safetensors(&bad, &rules).err().unwrap().to_string();
        assert!(e.contains("beyond the +-1e4"), "{e}");
        // A file without our metadata is not a DQN file.
        let plain = safetensors::serialize(vec![("x".to_string(), safetensors::tensor::TensorView::new(safetensors::Dtype::F32, vec![1], &[0, 0, 0, 0]).unwrap())], None).unwrap();
        assert!(QNet::from_safetensors(&plain, &rules).err().unwrap().to_string().contains("metadata"));
    }

    #[test]
    fn networks_are_capped_in_size_before_anything_is_allocated() {
        // The paper's network fits; 65536,65536 (4.3 G weights, 17 GB) does not, nor an
        // overflowing product, and nothing is allocated for them.
        assert_eq!(parameter_count(33, &[16, 8], 21), Some(33 * 16 + 16 + 16 * 8 + 8 + 8 * 21 + 21));
        assert!(parameter_count(33, &[4096, 2048, 1024, 512, 256], 21).is_some());
        assert_eq!(parameter_count(33, &[65_536, 65_536], 21), None);
        assert_eq!(parameter_count(usize::MAX, &[usize::MAX], 2), None);
        let e = QNet::new(33, &[65_536, 65_536], 21, &mut stream(1, Stream::Dqn, 0)).err().unwrap().to_string();
        assert!(e.contains("more than 16000000 weights"), "{e}");
        // A file whose metadata claims such layers is refused before its tensors are read.
        let rules = Rules::paper();
        let net = QNet::new(33, &[8], 21, &mut stream(1, Stream::Dqn, 0)).unwrap();
        let bytes = net.to_safetensors(&meta(&rules, &[65_536, 65_536])).unwrap();
        let e = QNet::from_safetensors(&bytes, &rules).err().unwrap().to_string();
        assert!(e.contains("more than 16000000 weights"), "{e}");
    }

    #[test]
    fn the_policy_acts_greedily_on_valid_actions_only() {
        let rules = Rules::paper();
        let net = QNet::new(33, &[8], 21, &mut stream(2, Stream::Dqn, 0)).unwrap();
        let mut p = DqnPolicy::new(net.clone(), meta(&rules, &[8]), rules.clone());
        let a = arena(&rules);
        let d = p.decide(&a);
        let q = net.q_values(&encode(&a, &rules)).unwrap();
        let k = greedy(&q, &valid_actions(&a, 10));
        assert_eq!(d.target, action_of(k, 10).map(|x| x.0));
        assert_ne!(d.target, Some(3), "never the herded robot");
        if let Some(t) = d.target {
            let dist = (a.robot(t).unwrap().pos - Vector2::new(4.0, 6.0)).norm();
            assert_eq!(d.predicted_delay, predictor().predict(dist, d.action));
        }
        assert_eq!(greedy(&[5.0, 1.0, 0.0], &[false, true, true]), 1);
    }

    /// Tracks numbered beyond the robot count (an anonymous tracker's ids) take the robot
    /// slots in id order: the decision names the track, as the same robots numbered 0..n
    /// would have it decided.
    #[test]
    fn track_ids_take_the_network_slots_in_order() {
        let rules = Rules::paper();
        let net = QNet::new(33, &[8], 21, &mut stream(2, Stream::Dqn, 0)).unwrap();
        let mut p = DqnPolicy::new(net, meta(&rules, &[8]), rules.clone());
        let numbered = arena(&rules);
        let mut tracked = numbered.clone();
        for r in &mut tracked.robots {
            r.id = 100 + 7 * r.id;
        }
        tracked.robots.reverse();
        let (a, b) = (p.decide(&numbered), p.decide(&tracked));
        assert!(a.target.is_some(), "the case needs an action");
        assert_eq!(b.target, a.target.map(|i| 100 + 7 * i));
        assert_eq!((b.action, b.predicted_delay, b.expected_reward), (a.action, a.predicted_delay, a.expected_reward));
    }
}
