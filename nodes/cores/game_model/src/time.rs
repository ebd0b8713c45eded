//! Game time. Every core works in seconds (f64); between processes time travels as integer
//! nanoseconds (ROS `builtin_interfaces/Time`). The plant keeps its clock in nanoseconds and
//! every side converts with the same function, so a value means the same bits everywhere.

/// Seconds for a nanosecond count.
pub fn from_nanos(ns: i64) -> f64 {
    ns as f64 / 1e9
}

/// Nanoseconds for a time in seconds (rounded).
pub fn to_nanos(t: f64) -> i64 {
    (t * 1e9).round() as i64
}

/// Control steps between sensor frames: a frame on every `round(control / sensor)`-th step.
pub fn sensor_period_steps(control_rate_hz: f64, sensor_rate_hz: f64) -> u64 {
    (control_rate_hz / sensor_rate_hz).round().max(1.0) as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_for_a_whole_game_at_50_hz() {
        for k in 0..=30_000i64 {
            let ns = k * 20_000_000;
            assert_eq!(to_nanos(from_nanos(ns)), ns);
        }
    }
}
