//! Action-delay predictor (paper Sec. VI, eqs. 24-25): t_a(d) = t_cr(d) + t_tr + t_ap,
//! with a cruise time linear in the drone-target distance and constant track and approach
//! times. Its parameters are fitted by running the planner and the drone model
//! (`shepherd delay fit`) so that the prediction is not shorter than the real delay.

use serde::{Deserialize, Serialize};

use crate::interfaces::Action;

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionDelayPredictor {
    /// t_cr(d) = cruise_intercept_s + cruise_s_per_m * d.
    pub cruise_intercept_s: f64,
    pub cruise_s_per_m: f64,
    /// t_tr: track phase, about constant (Table II).
    pub track_s: f64,
    /// t_ap for a head block (landing in front).
    pub approach_head_s: f64,
    /// t_ap for a top touch.
    pub approach_top_s: f64,
}

impl ActionDelayPredictor {
    /// Predicted delay t_a-hat(d) for an action on a target at horizontal distance `d` (eq. 25).
    /// `None` (wait) costs the cruise and track time of a flight to the target.
    pub fn predict(&self, d: f64, action: Action) -> f64 {
        let base = self.cruise_intercept_s + self.cruise_s_per_m * d.max(0.0) + self.track_s;
        base + match action {
            Action::None => 0.0,
            Action::Head => self.approach_head_s,
            Action::Top => self.approach_top_s,
        }
    }

    /// Rejects parameters that are not finite, negative, or would predict a delay longer than
    /// the game (`rules`' duration) for some target in its arena.
    pub fn validate(&self, rules: &crate::Rules) -> Result<(), crate::ModelError> {
        let game = rules.arena.duration;
        let diagonal = rules.arena.size * std::f64::consts::SQRT_2;
        let fields = [
            ("cruise_intercept_s", self.cruise_intercept_s, self.cruise_intercept_s),
            ("cruise_s_per_m", self.cruise_s_per_m, self.cruise_s_per_m * diagonal),
            ("track_s", self.track_s, self.track_s),
            ("approach_head_s", self.approach_head_s, self.approach_head_s),
            ("approach_top_s", self.approach_top_s, self.approach_top_s),
        ];
        for (name, v, seconds) in fields {
            let why = if !v.is_finite() || v < 0.0 {
                "must be a finite, non-negative number".to_string()
            } else if seconds > game {
                format!("predicts more than the game's {game} s")
            } else {
                continue;
            };
            return Err(crate::ModelError::BadParameter { name: format!("predictor.{name}"), value: v.to_string(), why });
        }
        let longest = self.predict(diagonal, Action::Top).max(self.predict(diagonal, Action::Head));
        if longest > game {
            return Err(crate::ModelError::BadParameter { name: "predictor".into(), value: format!("{longest:.1} s across the arena"), why: format!("predicts more than the game's {game} s") });
        }
        Ok(())
    }

    pub fn fingerprint(&self) -> String {
        crate::rules::fingerprint_of(self)
    }
}
