//! The reward lookup table r-hat(d, theta, t, a_j) of paper Table I, trained by Monte-Carlo
//! sampling (Algorithm 2, eq. 20): M states drawn uniformly inside each cell, each run
//! through the game model for t_a(d) + 2T with the action applied after the predicted
//! action delay, the cell keeping the mean of the instant reward (eq. 16).

use nalgebra::Vector2;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use game_model::rng::{child, stream, Stream};
use game_model::{action_reward, action_rewards, wrap_2pi, Action, ActionDelayPredictor, GroundRobot, PresetName, Rules};

pub const LUT_FORMAT: &str = "shepherd-lut";
/// The most samples per cell a table is built with (M = 1200 in the paper; 100,000 takes
/// about three minutes on two cores).
pub const MAX_SAMPLES_PER_CELL: usize = 100_000;
pub const LUT_VERSION: u32 = 1;

/// The table's axes (Table I): distance 0-20 m in 1 m bins, heading 0-360 deg in 45 deg
/// bins, time in period 0-Delta in 2 s bins, and the three operations. Heading bins are
/// centred on the eight compass headings (bin k covers 45k deg +- 22.5 deg), so that
/// "towards the sheepfold" (270 deg) and "along the edge" (0, 180 deg) are bin centres,
/// not bin boundaries.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LutAxes {
    pub distance_max: f64,
    pub distance_bins: usize,
    pub heading_bins: usize,
    pub period: f64,
    pub time_bins: usize,
}

impl LutAxes {
    pub fn table_i(rules: &Rules) -> LutAxes {
        let period = rules.robots.reversal_interval;
        LutAxes { distance_max: 20.0, distance_bins: 20, heading_bins: 8, period, time_bins: (period / 2.0).round().max(1.0) as usize }
    }
    pub fn state_cells(&self) -> usize {
        self.distance_bins * self.heading_bins * self.time_bins
    }
    pub fn cells(&self) -> usize {
        self.state_cells() * Action::ALL.len()
    }
    fn d_step(&self) -> f64 {
        self.distance_max / self.distance_bins as f64
    }
    fn h_step(&self) -> f64 {
        std::f64::consts::TAU / self.heading_bins as f64
    }
    fn t_step(&self) -> f64 {
        self.period / self.time_bins as f64
    }
    /// State-cell index of a continuous state; distances past the end fall in the last bin.
    pub fn state_index(&self, d: f64, heading: f64, time_in_period: f64) -> usize {
        let di = ((d.max(0.0) / self.d_step()) as usize).min(self.distance_bins - 1);
        let hi = ((wrap_2pi(heading + self.h_step() / 2.0) / self.h_step()) as usize) % self.heading_bins;
        let ti = ((time_in_period.rem_euclid(self.period) / self.t_step()) as usize).min(self.time_bins - 1);
        (di * self.heading_bins + hi) * self.time_bins + ti
    }
    /// The bounds of a state cell: (d, heading, time) ranges.
    pub fn cell_bounds(&self, state: usize) -> [(f64, f64); 3] {
        let ti = state % self.time_bins;
        let hi = (state / self.time_bins) % self.heading_bins;
        let di = state / (self.time_bins * self.heading_bins);
        let (ds, hs, ts) = (self.d_step(), self.h_step(), self.t_step());
        [(di as f64 * ds, (di + 1) as f64 * ds), ((hi as f64 - 0.5) * hs, (hi as f64 + 0.5) * hs), (ti as f64 * ts, (ti + 1) as f64 * ts)]
    }
}

/// How the samples of a state cell are drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// The three operations of a cell share their M sampled states and noise (common random
    /// numbers): their comparison in eq. 22 is not blurred by sampling noise.
    #[default]
    Common,
    /// Every table element (cell and operation) draws its own M states, as Algorithm 2
    /// samples each element on its own.
    Independent,
}

impl Sampling {
    pub fn as_str(self) -> &'static str {
        match self {
            Sampling::Common => "common",
            Sampling::Independent => "independent",
        }
    }
}

impl std::str::FromStr for Sampling {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "common" => Ok(Sampling::Common),
            "independent" => Ok(Sampling::Independent),
            other => Err(format!("unknown sampling '{other}' (expected 'common' or 'independent')")),
        }
    }
}

impl std::fmt::Display for Sampling {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What a table was built from; recorded in its file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LutMeta {
    pub format: String,
    pub version: u32,
    pub preset: PresetName,
    pub rules_fingerprint: String,
    pub predictor: ActionDelayPredictor,
    /// M of eq. 20.
    pub samples_per_cell: usize,
    /// Tables written before this field were built with common random numbers.
    #[serde(default)]
    pub sampling: Sampling,
    pub seed: u64,
    pub axes: LutAxes,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lut {
    pub meta: LutMeta,
    /// Mean reward per cell, index `state * 3 + action`, m.
    pub values: Vec<f64>,
}

/// Why a table could not be built or read. Messages read after the name of the file they
/// concern ("lut.json is not a LUT file: ...").
#[derive(Debug, thiserror::Error)]
pub enum LutError {
    #[error("is not a LUT file: {0}")]
    Parse(#[source] serde_json::Error),
    #[error("is a '{found}' file, not a '{LUT_FORMAT}' file")]
    Format { found: String },
    #[error("is not a LUT file: it has no meta.format")]
    NoFormat,
    #[error("has LUT format version {found}; this build reads version {LUT_VERSION} (rebuild it with `shepherd lut build`)")]
    Version { found: u32 },
    #[error("was built for the '{file_preset}' rules (fingerprint {file_fp}), not for the '{preset}' rules in use (fingerprint {fp}); rebuild it with `shepherd lut build --preset {preset}`")]
    RulesMismatch { file_preset: PresetName, file_fp: String, preset: PresetName, fp: String },
    #[error("is damaged: {0}")]
    Damaged(String),
    #[error("samples per cell must be from 1 to {MAX_SAMPLES_PER_CELL} (got {0})")]
    Samples(usize),
    #[error("cannot be built with this predictor: {0}")]
    Predictor(String),
}

impl Lut {
    /// Builds the table (Algorithm 2) in parallel. Every state cell draws its samples from
    /// its own seeded stream, so the result does not depend on the thread count. The three
    /// actions of a state cell share their sampled states (common random numbers), so
    /// their comparison in eq. 22 is not blurred by sampling noise. `progress` is called
    /// with the number of state cells just finished.
    pub fn build(rules: &Rules, predictor: &ActionDelayPredictor, samples: usize, seed: u64, progress: &(dyn Fn(usize) + Sync)) -> Result<Lut, LutError> {
        Lut::build_with(rules, predictor, samples, seed, Sampling::Common, progress)
    }

    /// Builds the table with the samples drawn as `sampling` says.
    pub fn build_with(rules: &Rules, predictor: &ActionDelayPredictor, samples: usize, seed: u64, sampling: Sampling, progress: &(dyn Fn(usize) + Sync)) -> Result<Lut, LutError> {
        if !(1..=MAX_SAMPLES_PER_CELL).contains(&samples) {
            return Err(LutError::Samples(samples));
        }
        // Each sample runs for t_a(d) + 2T: a predictor beyond the game would run for ever.
        predictor.validate(rules).map_err(|e| LutError::Predictor(e.to_string()))?;
        let axes = LutAxes::table_i(rules);
        let rr = &rules.robots;
        let period = rr.reversal_interval;
        let values: Vec<[f64; 3]> = (0..axes.state_cells())
            .into_par_iter()
            .map(|state| {
                let [(d0, d1), (h0, h1), (t0, t1)] = axes.cell_bounds(state);
                // One sampled state: distance, a robot at its heading and decision time
                // (one period in, so that a robot early in its period is mid-reversal).
                let draw = |rng: &mut game_model::rng::SimRng| {
                    let d = rng.gen_range(d0..d1);
                    let heading = rng.gen_range(h0..h1);
                    let tau = rng.gen_range(t0..t1);
                    let t_k = period + tau;
                    (d, t_k, GroundRobot::natural(0, Vector2::zeros(), heading, t_k, rr, child(rng)))
                };
                let mut sums = [0.0f64; 3];
                match sampling {
                    Sampling::Common => {
                        let mut rng = stream(seed, Stream::Lut, state as u64);
                        for _ in 0..samples {
                            let (d, t_k, robot) = draw(&mut rng);
                            let delays = Action::ALL.map(|a| predictor.predict(d, a));
                            for (s, r) in sums.iter_mut().zip(action_rewards(&robot, rr, t_k, delays)) {
                                *s += r;
                            }
                        }
                    }
                    Sampling::Independent => {
                        for a in Action::ALL {
                            let mut rng = stream(seed, Stream::LutElement, (state * 3 + a.index()) as u64);
                            for _ in 0..samples {
                                let (d, t_k, robot) = draw(&mut rng);
                                sums[a.index()] += action_reward(&robot, rr, t_k, a, predictor.predict(d, a));
                            }
                        }
                    }
                }
                progress(1);
                sums.map(|s| s / samples as f64)
            })
            .collect();
        Ok(Lut {
            meta: LutMeta {
                format: LUT_FORMAT.into(),
                version: LUT_VERSION,
                preset: rules.preset,
                rules_fingerprint: rules.fingerprint(),
                predictor: predictor.clone(),
                samples_per_cell: samples,
                sampling,
                seed,
                axes,
            },
            values: values.into_iter().flatten().collect(),
        })
    }

    /// r-hat(d, theta, t, a_j) (eq. 20).
    pub fn value(&self, d: f64, heading: f64, time_in_period: f64, action: Action) -> f64 {
        self.values[self.meta.axes.state_index(d, heading, time_in_period) * 3 + action.index()]
    }

    /// The greedy operation of a state cell (eq. 22 restricted to one target).
    pub fn best_action(&self, state: usize) -> Action {
        let v = &self.values[state * 3..state * 3 + 3];
        let best = (0..3).max_by(|&a, &b| v[a].total_cmp(&v[b])).expect("three actions");
        Action::from_index(best as u8).expect("index < 3")
    }

    /// Fraction of state cells whose greedy operation equals `other`'s: the estimate of
    /// pi_M(s, a*) of eq. 23 when `other` is a table with many more samples.
    pub fn argmax_agreement(&self, other: &Lut) -> f64 {
        let n = self.meta.axes.state_cells().min(other.meta.axes.state_cells());
        (0..n).filter(|&s| self.best_action(s) == other.best_action(s)).count() as f64 / n as f64
    }

    pub fn predictor(&self) -> &ActionDelayPredictor {
        &self.meta.predictor
    }

    /// The table as the text of a LUT file.
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("LUT serialises")
    }

    /// Reads the text of a LUT file and checks that it was built for `rules`.
    pub fn from_json(text: &str, rules: &Rules) -> Result<Lut, LutError> {
        let head: serde_json::Value = serde_json::from_str(text).map_err(LutError::Parse)?;
        let format = head.get("meta").and_then(|m| m.get("format")).and_then(|f| f.as_str()).ok_or(LutError::NoFormat)?;
        if format != LUT_FORMAT {
            return Err(LutError::Format { found: format.to_string() });
        }
        let version = head.get("meta").and_then(|m| m.get("version")).and_then(|v| v.as_u64()).unwrap_or(0) as u32;
        if version != LUT_VERSION {
            return Err(LutError::Version { found: version });
        }
        let lut: Lut = serde_json::from_value(head).map_err(LutError::Parse)?;
        if lut.meta.rules_fingerprint != rules.fingerprint() || lut.meta.preset != rules.preset {
            return Err(LutError::RulesMismatch { file_preset: lut.meta.preset, file_fp: lut.meta.rules_fingerprint.clone(), preset: rules.preset, fp: rules.fingerprint() });
        }
        if lut.meta.axes != LutAxes::table_i(rules) {
            return Err(LutError::Damaged(format!("its axes are not Table I's for the '{}' rules", rules.preset)));
        }
        if lut.values.len() != lut.meta.axes.cells() {
            return Err(LutError::Damaged(format!("{} values for {} cells", lut.values.len(), lut.meta.axes.cells())));
        }
        if !(1..=MAX_SAMPLES_PER_CELL).contains(&lut.meta.samples_per_cell) {
            return Err(LutError::Damaged(format!("samples_per_cell = {}: a table is built from 1 to {MAX_SAMPLES_PER_CELL} samples per cell", lut.meta.samples_per_cell)));
        }
        // A reward is a change of mean y: no robot moves further than across the arena and back.
        let bound = 2.0 * rules.arena.size;
        if let Some((i, v)) = lut.values.iter().enumerate().find(|(_, v)| !(v.is_finite() && v.abs() <= bound)) {
            return Err(LutError::Damaged(format!("value {i} = {v} is not a reward (finite, within +-{bound} m)")));
        }
        lut.meta.predictor.validate(rules).map_err(|e| LutError::Damaged(e.to_string()))?;
        Ok(lut)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn predictor() -> ActionDelayPredictor {
        ActionDelayPredictor { cruise_intercept_s: 1.0, cruise_s_per_m: 0.4, track_s: 1.5, approach_head_s: 2.5, approach_top_s: 2.0, detour_clearance_m: 0.0, detour_s_per_m: 0.0 }
    }

    #[test]
    fn indexing_round_trips() {
        let axes = LutAxes::table_i(&Rules::paper());
        assert_eq!(axes.cells(), 20 * 8 * 10 * 3);
        for s in [0, 17, 333, axes.state_cells() - 1] {
            let [(d0, d1), (h0, h1), (t0, t1)] = axes.cell_bounds(s);
            assert_eq!(axes.state_index((d0 + d1) / 2.0, (h0 + h1) / 2.0, (t0 + t1) / 2.0), s);
        }
        assert_eq!(axes.state_index(35.0, -0.1, 39.0), axes.state_index(19.5, 6.2, 19.0));
    }

    #[test]
    fn build_is_deterministic_and_independent_of_threads() {
        let rules = Rules::paper();
        let a = Lut::build(&rules, &predictor(), 3, 7, &|_| {}).unwrap();
        let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let b = pool.install(|| Lut::build(&rules, &predictor(), 3, 7, &|_| {})).unwrap();
        assert_eq!(a, b);
        let c = Lut::build(&rules, &predictor(), 3, 8, &|_| {}).unwrap();
        assert_ne!(a.values, c.values);
    }

    #[test]
    fn file_text_round_trips_and_other_rules_are_refused() {
        let rules = Rules::paper();
        let lut = Lut::build(&rules, &predictor(), 1, 1, &|_| {}).unwrap();
        let text = lut.to_json();
        assert_eq!(Lut::from_json(&text, &rules).unwrap(), lut);
        let err = Lut::from_json(&text, &Rules::iarc()).unwrap_err().to_string();
        assert!(err.contains("built for the 'paper' rules") && err.contains("'iarc'"), "{err}");
        assert!(Lut::from_json("{\"meta\": {\"format\": \"x\"}}", &rules).unwrap_err().to_string().contains("not a 'shepherd-lut' file"));
        assert!(Lut::from_json("{\"values\": []}", &rules).unwrap_err().to_string().contains("no meta.format"));
        let mut edited = lut.clone();
        edited.values[5] = 1e9;
        assert!(Lut::from_json(&edited.to_json(), &rules).unwrap_err().to_string().contains("value 5 = 1000000000 is not a reward"));
        edited.values.pop();
        let cells = lut.meta.axes.cells();
        assert!(Lut::from_json(&edited.to_json(), &rules).unwrap_err().to_string().contains(&format!("{} values for {cells} cells", cells - 1)));
        let mut axes = lut.clone();
        axes.meta.axes.distance_bins += 1;
        assert!(Lut::from_json(&axes.to_json(), &rules).unwrap_err().to_string().contains("axes are not Table I's"));
        let huge = ActionDelayPredictor { track_s: 1e30, ..predictor() };
        assert!(Lut::build(&rules, &huge, 1, 1, &|_| {}).unwrap_err().to_string().contains("predictor.track_s"));
        assert!(Lut::build(&rules, &predictor(), MAX_SAMPLES_PER_CELL + 1, 1, &|_| {}).is_err());
        assert!(Lut::from_json("{trunc", &rules).unwrap_err().to_string().contains("is not a LUT file"));
        let mut zero = lut.clone();
        zero.meta.samples_per_cell = 0;
        assert!(Lut::from_json(&zero.to_json(), &rules).unwrap_err().to_string().contains("samples_per_cell = 0"));
    }

    #[test]
    fn best_head_touch_on_a_southbound_robot_is_late_in_the_period() {
        // Paper Sec. VII-B: the LUT policy head-touches a sheep at the end of a period
        // (15 < t mod T < 20), a double U-turn with the timer's reversal. With a zero
        // action delay the decision time is the touch time.
        let rules = Rules::paper();
        let zero = ActionDelayPredictor { cruise_intercept_s: 0.0, cruise_s_per_m: 0.0, track_s: 0.0, approach_head_s: 0.0, approach_top_s: 0.0, detour_clearance_m: 0.0, detour_s_per_m: 0.0 };
        let lut = Lut::build(&rules, &zero, 200, 3, &|_| {}).unwrap();
        let south = 270f64.to_radians();
        let row: Vec<f64> = (0..10).map(|k| lut.value(0.5, south, 2.0 * k as f64 + 1.0, Action::Head)).collect();
        let best = (0..10).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap();
        assert!(best >= 7, "best head-touch time bin {best}: {row:?}");
        assert!(row[best] > 3.0, "{row:?}");
        // Early in its southbound period, turning it back north costs.
        assert!(row[1] < 0.0, "{row:?}");
        // Doing nothing is worth nothing (eq. 11), up to sampling noise.
        for k in 0..lut.meta.axes.state_cells() {
            assert!(lut.values[k * 3].abs() < 0.3, "cell {k}: {}", lut.values[k * 3]);
        }
    }

    #[test]
    fn independent_sampling_estimates_the_same_table_with_its_own_draws() {
        let rules = Rules::paper();
        let common = Lut::build_with(&rules, &predictor(), 150, 1, Sampling::Common, &|_| {}).unwrap();
        let indep = Lut::build_with(&rules, &predictor(), 150, 1, Sampling::Independent, &|_| {}).unwrap();
        assert_eq!(indep.meta.sampling, Sampling::Independent);
        assert_ne!(common.values, indep.values);
        // Both estimate eq. 20's expectation: the mean gap over every element is small...
        let n = common.values.len() as f64;
        let gap = common.values.iter().zip(&indep.values).map(|(a, b)| (a - b).abs()).sum::<f64>() / n;
        assert!(gap < 0.4, "mean |common - independent| = {gap} m");
        // ...but the no-action baseline is exactly shared only by common random numbers;
        // sampled on its own it carries the sampling noise of eq. 11 (the paper's flat
        // Fig. 7(c) start comes from there).
        let none_spread = |l: &Lut| (0..l.meta.axes.state_cells()).map(|k| l.values[k * 3].abs()).sum::<f64>() / l.meta.axes.state_cells() as f64;
        assert!(none_spread(&indep) > none_spread(&common), "{} vs {}", none_spread(&indep), none_spread(&common));
        // Deterministic, and recorded in the file.
        assert_eq!(Lut::build_with(&rules, &predictor(), 150, 1, Sampling::Independent, &|_| {}).unwrap(), indep);
        assert_eq!(Lut::from_json(&indep.to_json(), &rules).unwrap().meta.sampling, Sampling::Independent);
    }
}
