//! Training the DQN of Algorithm 1 in the paper's own simulation loop (ideal execution):
//! at each decision the state s^k (eq. 14) is observed, an action is drawn epsilon-greedy,
//! its delay t_a^k comes from the action-delay predictor, the game runs to t^k + t_a^k, the
//! action takes effect, and the instant reward r^k = -sum_i (y-bar_i^{k+1} - y-bar_i^k)
//! (eq. 16, the periodic mean states of eq. 10) is observed; (s^k, a^k, r^k, s^{k+1}) goes to
//! a replay buffer, minibatches from it train the network against a target network that
//! is synchronised every `target_every` steps. Everything random comes from the seeded
//! streams; with one candle thread a run is reproducible bit for bit.

use candle_core::{DType, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::Rng;
use serde::{Deserialize, Serialize};

use game_model::rng::{stream, Stream};
use game_model::{periodic_mean_state, ActionDelayPredictor, RobotStatus};
use policies::dqn::{self, action_count, action_of, encode, greedy, state_dim, valid_actions, DqnError, DqnMeta, QNet, DQN_FORMAT};
use pipeline::decider::PolicySpec;

use crate::game::LoopConfig;
use crate::ideal::IdealGame;

/// Settings of a training run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainParams {
    /// Training steps (decisions).
    pub steps: u64,
    pub hidden: Vec<usize>,
    /// Discount per decision.
    pub gamma: f64,
    pub learning_rate: f64,
    pub batch: usize,
    pub buffer: usize,
    /// Steps before the first update.
    pub learn_start: u64,
    /// Steps between target network synchronisations.
    pub target_every: u64,
    pub epsilon_start: f64,
    pub epsilon_end: f64,
    /// Fraction of the run over which epsilon falls linearly.
    pub epsilon_decay: f64,
    /// Steps between evaluations of the greedy policy (the learning curve).
    pub eval_every: u64,
    /// Games of each evaluation (tuning seeds, not the report's 1..100).
    pub eval_seeds: Vec<u64>,
    pub seed: u64,
}

impl Default for TrainParams {
    fn default() -> Self {
        TrainParams {
            steps: 20_000,
            hidden: dqn::DEFAULT_LAYERS.to_vec(),
            gamma: 0.9,
            learning_rate: 5e-4,
            batch: 64,
            buffer: 50_000,
            learn_start: 1_000,
            target_every: 500,
            epsilon_start: 1.0,
            epsilon_end: 0.05,
            epsilon_decay: 0.5,
            eval_every: 1_000,
            eval_seeds: (901..=905).collect(),
            seed: 1,
        }
    }
}

impl TrainParams {
    pub fn validate(&self) -> Result<(), String> {
        let checks: [(&str, bool); 9] = [
            ("steps", self.steps >= 1),
            ("hidden", !self.hidden.is_empty() && self.hidden.iter().all(|&h| (1..=65_536).contains(&h))),
            // At any robot count up to 255 (the largest), within the network size cap.
            ("hidden (layers past the cap of 16 M weights and biases)", policies::dqn::parameter_count(policies::dqn::state_dim(255), &self.hidden, policies::dqn::action_count(255)).is_some()),
            ("gamma", (0.0..1.0).contains(&self.gamma)),
            ("learning_rate", self.learning_rate.is_finite() && self.learning_rate > 0.0 && self.learning_rate < 1.0),
            ("batch", (1..=65_536).contains(&self.batch)),
            ("buffer", self.buffer >= self.batch),
            ("epsilon", (0.0..=1.0).contains(&self.epsilon_start) && (0.0..=1.0).contains(&self.epsilon_end) && (0.0..=1.0).contains(&self.epsilon_decay)),
            ("eval_every", self.eval_every >= 1),
        ];
        match checks.iter().find(|(_, ok)| !ok) {
            Some((name, _)) => Err(format!("bad training setting {name}")),
            None => Ok(()),
        }
    }

    fn epsilon(&self, step: u64) -> f64 {
        let span = (self.epsilon_decay * self.steps as f64).max(1.0);
        let f = (step as f64 / span).min(1.0);
        self.epsilon_start + (self.epsilon_end - self.epsilon_start) * f
    }
}

/// One point of the learning curve (paper Fig. 6(c)).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub steps: u64,
    pub episodes: u64,
    pub epsilon: f64,
    /// Mean loss over the updates since the last point.
    pub loss: f64,
    /// The greedy policy on the evaluation games.
    pub herded_mean: f64,
    pub driven_distance_mean_m: f64,
}

/// What training made.
pub struct Trained {
    pub net: QNet,
    pub meta: DqnMeta,
    pub curve: Vec<CurvePoint>,
}

struct Transition {
    s: Vec<f32>,
    a: u32,
    r: f32,
    s2: Vec<f32>,
    valid2: Vec<bool>,
    done: bool,
}

/// Sum over robots of y-bar (eq. 10), the herded at 0 and no mean below the sheepfold.
fn mean_y_sum(game: &IdealGame) -> f64 {
    let w = &game.world;
    w.robots
        .iter()
        .map(|r| match r.status {
            RobotStatus::Herded => 0.0,
            RobotStatus::Active => periodic_mean_state(&r.noise_free(), &w.rules.robots, w.t).y.max(0.0),
            _ => r.pos.y,
        })
        .sum()
}

/// Greedy games of `net` in ideal execution: (herded mean, d_sum mean).
pub fn evaluate(cfg: &LoopConfig, net: &QNet, meta: &DqnMeta, seeds: &[u64]) -> (f64, f64) {
    let spec = PolicySpec::Dqn { net: net.clone(), meta: meta.clone() };
    let cfg = cfg.clone().with_execution(crate::Execution::Ideal);
    let (mut h, mut d) = (0.0, 0.0);
    for &seed in seeds {
        let r = crate::ideal::run_ideal_episode(&cfg, seed, &spec, None);
        h += f64::from(r.score.herded);
        d += r.score.driven_distance;
    }
    let n = seeds.len().max(1) as f64;
    (h / n, d / n)
}

/// Trains a network for `cfg`'s rules with `predictor` as the action delay. `progress` is
/// told of each step done.
pub fn train(cfg: &LoopConfig, predictor: &ActionDelayPredictor, p: &TrainParams, progress: &dyn Fn(u64)) -> Result<Trained, DqnError> {
    p.validate().map_err(DqnError::Meta)?;
    let rules = &cfg.rules;
    let n = rules.robots.count;
    let (dim, actions) = (state_dim(n), action_count(n));
    let mut rng = stream(p.seed, Stream::Dqn, 0);
    let net = QNet::new(dim, &p.hidden, actions, &mut rng)?;
    let target = net.duplicate()?;
    let mut opt = AdamW::new(net.vars(), ParamsAdamW { lr: p.learning_rate, weight_decay: 0.0, ..Default::default() })?;
    let meta = |steps| DqnMeta {
        format: DQN_FORMAT.into(),
        preset: rules.preset,
        rules_fingerprint: rules.fingerprint(),
        predictor: predictor.clone(),
        hidden: p.hidden.clone(),
        robots: n,
        steps,
        seed: p.seed,
        gamma: p.gamma,
    };
    let dev = Device::Cpu;
    let mut buffer: Vec<Transition> = Vec::with_capacity(p.buffer.min(1 << 20));
    let mut next_slot = 0usize;
    let mut curve = Vec::new();
    let (mut losses, mut updates) = (0.0f64, 0u64);
    let mut episode = 0u64;
    let mut game = IdealGame::new(cfg, 1_000_000 + episode);
    let mut step = 0u64;
    let (h0, d0) = evaluate(cfg, &net, &meta(0), &p.eval_seeds);
    curve.push(CurvePoint { steps: 0, episodes: 0, epsilon: p.epsilon(0), loss: 0.0, herded_mean: h0, driven_distance_mean_m: d0 });
    while step < p.steps {
        if game.finished() {
            episode += 1;
            game = IdealGame::new(cfg, 1_000_000 + episode);
        }
        let arena = game.arena();
        let s = encode(&arena, rules);
        let valid = valid_actions(&arena, n);
        let eps = p.epsilon(step);
        let k = if rng.gen_bool(eps) {
            let choices: Vec<usize> = (0..actions).filter(|&k| valid[k]).collect();
            choices[rng.gen_range(0..choices.len())]
        } else {
            greedy(&net.q_values(&s)?, &valid)
        };
        let decision = match action_of(k, n) {
            Some((target_id, action)) => {
                let delay = arena.robot(target_id).map_or(predictor.predict(0.0, action), |r| predictor.predict_in(rules, &arena, r, action));
                game_model::interfaces::Decision::act(arena.t, target_id, action, delay, 0.0)
            }
            None => game_model::interfaces::Decision::wait(arena.t),
        };
        let before = mean_y_sum(&game);
        game.execute(&decision, None);
        let after = mean_y_sum(&game);
        let arena2 = game.arena();
        let t = Transition { s, a: k as u32, r: (before - after) as f32, s2: encode(&arena2, rules), valid2: valid_actions(&arena2, n), done: game.finished() };
        if buffer.len() < p.buffer {
            buffer.push(t);
        } else {
            buffer[next_slot] = t;
            next_slot = (next_slot + 1) % p.buffer;
        }
        step += 1;
        if step >= p.learn_start && buffer.len() >= p.batch {
            let idx: Vec<usize> = (0..p.batch).map(|_| rng.gen_range(0..buffer.len())).collect();
            let b = p.batch;
            let s: Vec<f32> = idx.iter().flat_map(|&i| buffer[i].s.iter().copied()).collect();
            let s2: Vec<f32> = idx.iter().flat_map(|&i| buffer[i].s2.iter().copied()).collect();
            let a: Vec<u32> = idx.iter().map(|&i| buffer[i].a).collect();
            let r: Vec<f32> = idx.iter().map(|&i| buffer[i].r).collect();
            let cont: Vec<f32> = idx.iter().map(|&i| if buffer[i].done { 0.0 } else { p.gamma as f32 }).collect();
            let mask: Vec<f32> = idx.iter().flat_map(|&i| buffer[i].valid2.iter().map(|&ok| if ok { 0.0 } else { -1e9 })).collect();
            let s = Tensor::from_vec(s, (b, dim), &dev)?;
            let s2 = Tensor::from_vec(s2, (b, dim), &dev)?;
            let a = Tensor::from_vec(a, (b, 1), &dev)?;
            let r = Tensor::from_vec(r, b, &dev)?;
            let cont = Tensor::from_vec(cont, b, &dev)?;
            let mask = Tensor::from_vec(mask, (b, actions), &dev)?;
            let q = net.forward(&s)?.gather(&a, 1)?.squeeze(1)?;
            let next = target.forward(&s2)?.add(&mask)?.max(1)?.detach();
            let y = r.add(&cont.mul(&next)?)?.detach();
            // Huber loss: 0.5 m^2 + (|d| - m) with m = min(|d|, 1).
            let d = q.sub(&y)?.abs()?;
            let m = d.clamp(0f32, 1f32)?;
            let loss = (m.sqr()?.affine(0.5, 0.0)? + d.sub(&m)?)?.mean_all()?;
            opt.backward_step(&loss)?;
            losses += f64::from(loss.to_dtype(DType::F32)?.to_scalar::<f32>()?);
            updates += 1;
            if step.is_multiple_of(p.target_every) {
                target.copy_from(&net)?;
            }
        }
        if step.is_multiple_of(p.eval_every) || step == p.steps {
            let (h, d) = evaluate(cfg, &net, &meta(step), &p.eval_seeds);
            curve.push(CurvePoint { steps: step, episodes: episode, epsilon: eps, loss: if updates > 0 { losses / updates as f64 } else { 0.0 }, herded_mean: h, driven_distance_mean_m: d });
            losses = 0.0;
            updates = 0;
        }
        progress(1);
    }
    Ok(Trained { meta: meta(step), net, curve })
}
