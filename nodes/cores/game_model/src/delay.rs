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

    /// Rejects non-finite or negative parameters.
    pub fn validate(&self) -> Result<(), crate::ModelError> {
        let fields = [
            ("cruise_intercept_s", self.cruise_intercept_s),
            ("cruise_s_per_m", self.cruise_s_per_m),
            ("track_s", self.track_s),
            ("approach_head_s", self.approach_head_s),
            ("approach_top_s", self.approach_top_s),
        ];
        for (name, v) in fields {
            if !v.is_finite() || v < 0.0 {
                return Err(crate::ModelError::BadParameter {
                    name: format!("predictor.{name}"),
                    value: v.to_string(),
                    why: "must be a finite, non-negative number of seconds".into(),
                });
            }
        }
        Ok(())
    }

    pub fn fingerprint(&self) -> String {
        crate::rules::fingerprint_of(self)
    }
}
