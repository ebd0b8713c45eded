//! Rule presets: every number of the game is a named parameter here (see
//! `docs/sources.md` for where each value comes from).

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

use crate::ModelError;

/// Which rule set a game follows.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PresetName {
    /// As the paper's own simulation (Sec. III and VII).
    Paper,
    /// As the IARC 2017 ground-robot firmware.
    Iarc,
}

impl PresetName {
    pub const ALL: [PresetName; 2] = [PresetName::Paper, PresetName::Iarc];
    pub fn as_str(self) -> &'static str {
        match self {
            PresetName::Paper => "paper",
            PresetName::Iarc => "iarc",
        }
    }
    pub fn rules(self) -> Rules {
        match self {
            PresetName::Paper => Rules::paper(),
            PresetName::Iarc => Rules::iarc(),
        }
    }
}

impl fmt::Display for PresetName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

impl FromStr for PresetName {
    type Err = ModelError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(PresetName::Paper),
            "iarc" => Ok(PresetName::Iarc),
            other => Err(ModelError::UnknownPreset(other.to_string())),
        }
    }
}

/// Direction of a top-touch turn.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TopTouchTurn {
    /// pi/4 to the left or right at random (the prose of paper Sec. II).
    #[serde(alias = "random_left_right")]
    RandomSide,
    /// The same way as the reversal (paper eqs. 7-8: one signed turn rate omega0 for every
    /// rotation on the stack).
    WithReversal,
    /// Always clockwise (firmware).
    Clockwise,
}

/// What a trigger does to a robot that is already turning.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TriggerDuringTurn {
    /// Push onto the rotation stack (paper eq. 8, Fig. 2).
    Stack,
    /// Ignored while turning (firmware bumper).
    Ignore,
    /// Cancels the turn in progress and replaces it (firmware top touch).
    Interrupt,
    /// Ignored during a reversal; cancels a top touch in progress and replaces it
    /// (firmware v2.2 bumper: a bumper hit during a top touch reverses).
    IgnoreWhileReversing,
}

/// Whose clock the reversal timer and the noise bursts run on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Timers {
    /// One global schedule (paper eq. 1): reversals at k Delta, bursts at k noise_interval.
    Global,
    /// Each robot's own clock (firmware v2.2): a burst starts `noise_interval` after the
    /// previous one started; the reversal comes `reversal_interval` after the previous one,
    /// but waits out a noise burst or a top touch in progress, so robots drift apart.
    PerRobot,
}

/// What happens to a ground robot that reaches a non-green edge.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExitRule {
    /// It stops there for good and leaves play (no timer, no action turns it again).
    #[serde(alias = "stop_at_edge")]
    StallAtEdge,
    /// It is held at the edge (it cannot drive through it) but stays in play: the timer
    /// and the drone's actions still turn it, and it drives back into the arena.
    HoldAtEdge,
    /// It leaves the arena and is lost (competition rules).
    RemoveAsLost,
}

/// The ground robots ("sheep", targets).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroundRobotRules {
    pub count: usize,
    /// Linear speed v0 (paper eq. 7), m/s.
    pub speed: f64,
    /// Body radius, m: the head-touch radius is this plus the drone's footprint (eq. 5).
    pub radius: f64,
    /// Height of the top plate above ground, m.
    pub height: f64,
    /// Radius R2 of the top touch pad, m (eq. 6).
    pub top_pad_radius: f64,
    /// Start circle around the arena centre, m.
    pub start_radius: f64,
    /// Reversal period Delta of the global timer, s (eq. 1).
    pub reversal_interval: f64,
    /// The timer also fires at t = 0 (eq. 1: delta_timer = 1 when t mod Delta = 0), so the
    /// robots start with a reversal; otherwise the first one comes at t = Delta.
    pub reversal_at_start: bool,
    /// Time a 180 deg reversal takes, s: pi / omega0 (eq. 8).
    pub reversal_duration: f64,
    /// Sign of the reversal rotation: +1 counter-clockwise, -1 clockwise.
    pub reversal_direction: f64,
    /// Turn of a top touch, rad.
    pub top_touch_angle: f64,
    pub top_touch_turn: TopTouchTurn,
    /// Heading noise: a burst of constant heading rate starts every `noise_interval` s
    /// (aligned with the global timer) and lasts `noise_duration` s.
    pub noise_interval: f64,
    pub noise_duration: f64,
    /// Each burst turns the heading by a uniform amount in +-this, rad (zero mean, eq. 7's nu).
    pub noise_max_heading_change: f64,
    pub timers: Timers,
    /// A top touch cancels a noise burst in progress (firmware v2.2).
    pub top_touch_cancels_noise: bool,
    /// Overlapping robots are pushed apart (bodies are solid; the firmware robots are).
    pub separate_overlaps: bool,
    /// Head touch or bumper while turning.
    pub head_touch_during_turn: TriggerDuringTurn,
    /// Top touch while turning.
    pub top_touch_during_turn: TriggerDuringTurn,
    pub exit_rule: ExitRule,
    /// Robots bump into each other and into obstacle robots with their front bumper.
    pub bumper_collisions: bool,
}

impl GroundRobotRules {
    /// Angular velocity omega0 of a turn in place, rad/s (eq. 7).
    pub fn turn_rate(&self) -> f64 {
        PI / self.reversal_duration
    }
    /// Time a top touch adds to t_turn: pi / (4 omega0) for the paper (eq. 8).
    pub fn top_touch_duration(&self) -> f64 {
        self.top_touch_angle / self.turn_rate()
    }
    /// Time left of the timer's reversal for a robot in its natural state at game time `t`
    /// (no action applied; the global schedule of eq. 1): the rest of the reversal early in a
    /// period, 0 otherwise.
    pub fn timer_reversal_left(&self, t: f64) -> f64 {
        let periods = (t / self.reversal_interval).floor();
        self.reversal_left(t, t - periods * self.reversal_interval)
    }

    /// As `timer_reversal_left`, for a robot `time_in_period` into its own period at game
    /// time `t` (firmware clocks): a reversal began `time_in_period` ago, unless that is the
    /// power-on and the timer does not fire at t = 0.
    pub fn reversal_left(&self, t: f64, time_in_period: f64) -> f64 {
        let reversed = t - time_in_period >= 0.5 * self.reversal_interval;
        if (reversed || self.reversal_at_start) && time_in_period < self.reversal_duration {
            self.reversal_duration - time_in_period
        } else {
            0.0
        }
    }
}

/// The obstacle robots ("wolves").
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ObstacleRules {
    pub count: usize,
    /// Radius of the circle they drive around the arena centre, m.
    pub circle_radius: f64,
    pub speed: f64,
    /// +1 counter-clockwise, -1 clockwise.
    pub direction: f64,
    pub body_radius: f64,
    /// Height of the pole the drone must not touch, m.
    pub pole_height: f64,
    /// They stop for any robot (ground or obstacle) and for a landed drone in front of
    /// them (firmware v2.2), not only for driving ground robots.
    pub stop_for_anything: bool,
}

/// The aerial robot as the plant models it (setpoint in, state out).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DroneRules {
    /// Start position (x, y), on the ground, m.
    pub start: [f64; 2],
    pub max_horizontal_speed: f64,
    pub max_vertical_speed: f64,
    pub max_acceleration: f64,
    /// First-order velocity response time constant, s.
    pub velocity_time_constant: f64,
    /// Position-error to velocity gain of the vehicle's own position loop, 1/s.
    pub position_gain: f64,
    /// Horizontal footprint radius (legs / guard), m.
    pub radius: f64,
    /// The drone counts as standing on the ground in front of a robot below this altitude, m.
    pub head_block_max_altitude: f64,
    /// Contact tolerance when coming down on a robot's top, m.
    pub top_touch_tolerance: f64,
    /// Competition ceiling, m.
    pub max_altitude: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArenaRules {
    /// Side of the square arena, m. The green edge (sheepfold) is y = 0 (paper Sec. IV-B).
    pub size: f64,
    /// Game length T_total, s.
    pub duration: f64,
    /// A robot leaves the arena (scores, or is lost) this far past an edge line, m
    /// (0: on the line).
    pub removal_margin: f64,
}

/// A complete rule set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rules {
    pub preset: PresetName,
    pub arena: ArenaRules,
    pub robots: GroundRobotRules,
    pub obstacles: ObstacleRules,
    pub drone: DroneRules,
}

impl Rules {
    /// The paper's simulation (Sec. VII): 2 m start circle, no obstacle robots in the
    /// herding simulation. Where the paper can be read two ways, the model equations it
    /// integrates come before its prose:
    ///
    /// - `top_touch_turn: with_reversal`. Sec. II says a top touch turns the robot "to the
    ///   right or left randomly", but the model of eqs. 7-8 adds pi/(4 omega0) to t_turn and
    ///   rotates at the one signed rate omega0, the way of the reversal (so does the real
    ///   firmware, in its own direction). `random_side` keeps the prose.
    /// - `reversal_at_start: true`. Eq. 1 fires the timer when t mod Delta = 0, t = 0
    ///   included.
    /// - `exit_rule: hold_at_edge`. Sec. VII: "when one sheep touches the boundary ... it
    ///   stops moving". No equation takes a robot out of eqs. 1, 7 and 8, so it stops moving
    ///   at the edge while its timer and the drone's actions still turn it back into the
    ///   arena; `stall_at_edge` (stopped for good) is the other reading.
    pub fn paper() -> Rules {
        Rules {
            preset: PresetName::Paper,
            arena: ArenaRules { size: 20.0, duration: 600.0, removal_margin: 0.0 },
            robots: GroundRobotRules {
                count: 10,
                speed: 0.33,
                radius: 0.17,
                height: 0.10,
                top_pad_radius: 0.17,
                start_radius: 2.0,
                reversal_interval: 20.0,
                reversal_at_start: true,
                reversal_duration: 2.456,
                reversal_direction: 1.0,
                top_touch_angle: PI / 4.0,
                top_touch_turn: TopTouchTurn::WithReversal,
                noise_interval: 2.5,
                noise_duration: 2.5,
                noise_max_heading_change: 5.0_f64.to_radians(),
                timers: Timers::Global,
                top_touch_cancels_noise: false,
                separate_overlaps: false,
                head_touch_during_turn: TriggerDuringTurn::Stack,
                top_touch_during_turn: TriggerDuringTurn::Stack,
                exit_rule: ExitRule::HoldAtEdge,
                bumper_collisions: false,
            },
            obstacles: ObstacleRules {
                count: 0,
                circle_radius: 5.0,
                speed: 0.33,
                direction: -1.0,
                body_radius: 0.17,
                pole_height: 2.0,
                stop_for_anything: false,
            },
            drone: DroneRules::default_vehicle(),
        }
    }

    /// The ground-robot firmware v2.2, Create 2 build (mission7-rules.md, "Firmware v2.2 vs
    /// the iarc preset"): 1 m start circle; reversals of 2.15 s (`reverseLength`) and top
    /// touches of a quarter of that, 45 deg clockwise; noise bursts of 0.85 s every 5 s and
    /// the 20 s reversal, each on the robot's own clock (the reversal waits out a burst or a
    /// top touch); a bumper hit is ignored while reversing and reverses during a top touch;
    /// a top touch cancels a burst; robots are 0.2 m tall, solid (pushed apart), and leave
    /// 0.5 m past a line (lost unless it is the green one); 4 obstacle robots on 5 m circles
    /// that stop for anything in front of them, a landed drone included.
    /// `docs/rules/iarc-before-v2.2.yaml` keeps the values of the preset before these fixes.
    pub fn iarc() -> Rules {
        let paper = Rules::paper();
        Rules {
            preset: PresetName::Iarc,
            arena: ArenaRules { removal_margin: 0.5, ..paper.arena },
            robots: GroundRobotRules {
                start_radius: 1.0,
                height: 0.20,
                // The firmware's reversal timer first fires 20 s after power-on.
                reversal_at_start: false,
                reversal_duration: 2.15,
                reversal_direction: -1.0,
                top_touch_turn: TopTouchTurn::Clockwise,
                noise_interval: 5.0,
                noise_duration: 0.85,
                noise_max_heading_change: 12.5_f64.to_radians(),
                timers: Timers::PerRobot,
                top_touch_cancels_noise: true,
                separate_overlaps: true,
                head_touch_during_turn: TriggerDuringTurn::IgnoreWhileReversing,
                top_touch_during_turn: TriggerDuringTurn::Interrupt,
                exit_rule: ExitRule::RemoveAsLost,
                bumper_collisions: true,
                ..paper.robots
            },
            obstacles: ObstacleRules { count: 4, stop_for_anything: true, ..paper.obstacles },
            ..paper
        }
    }

    /// Time since the last reversal trigger, in [0, Delta) (the LUT's t axis).
    pub fn time_in_period(&self, t: f64) -> f64 {
        t.rem_euclid(self.robots.reversal_interval)
    }

    /// Distance between drone and robot centres at which a robot's bumper meets the landed
    /// drone: R1 of eq. 5.
    pub fn head_touch_radius(&self) -> f64 {
        self.robots.radius + self.drone.radius
    }

    /// Checks that the numbers make a playable game.
    pub fn validate(&self) -> Result<(), ModelError> {
        let r = &self.robots;
        let positive = [
            ("arena.size", self.arena.size),
            ("arena.duration", self.arena.duration),
            ("robots.speed", r.speed),
            ("robots.radius", r.radius),
            ("robots.reversal_interval", r.reversal_interval),
            ("robots.reversal_duration", r.reversal_duration),
            ("robots.noise_interval", r.noise_interval),
            ("robots.noise_duration", r.noise_duration),
            ("drone.max_horizontal_speed", self.drone.max_horizontal_speed),
            ("drone.max_vertical_speed", self.drone.max_vertical_speed),
            ("drone.max_acceleration", self.drone.max_acceleration),
            ("drone.velocity_time_constant", self.drone.velocity_time_constant),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ModelError::BadParameter { name: name.into(), value: v.to_string(), why: "must be a positive number".into() });
            }
        }
        if r.noise_duration > r.noise_interval {
            return Err(ModelError::BadParameter {
                name: "robots.noise_duration".into(),
                value: r.noise_duration.to_string(),
                why: "must not exceed robots.noise_interval".into(),
            });
        }
        if r.reversal_duration >= r.reversal_interval {
            return Err(ModelError::BadParameter {
                name: "robots.reversal_duration".into(),
                value: r.reversal_duration.to_string(),
                why: "must be shorter than robots.reversal_interval".into(),
            });
        }
        let m = self.arena.removal_margin;
        if !(m.is_finite() && m >= 0.0 && m < self.arena.size / 2.0) {
            return Err(ModelError::BadParameter { name: "arena.removal_margin".into(), value: m.to_string(), why: "must be from 0 to half the arena size".into() });
        }
        if r.count == 0 || r.count > 255 {
            return Err(ModelError::BadParameter { name: "robots.count".into(), value: r.count.to_string(), why: "must be 1..=255".into() });
        }
        // Obstacle ids share the robots' u8 id space on the wire, and each is allocated
        // for up front: a count without bound overflowed a capacity (hostile probe).
        if self.obstacles.count > 255 {
            return Err(ModelError::BadParameter { name: "obstacles.count".into(), value: self.obstacles.count.to_string(), why: "must be 0..=255".into() });
        }
        // Every other number within a physical range: finite is not enough (robots.speed =
        // 1e300, arena.size = 1e308 or a negative drone.position_gain made games that
        // "herd" with an idle drone or never end). The bounds are generous, about 100 times
        // what any preset uses, and the same for every preset.
        let size = self.arena.size;
        let d = &self.drone;
        let o = &self.obstacles;
        let within = [
            ("arena.size", size, 1.0, 1000.0, "m"),
            ("arena.duration", self.arena.duration, 1e-3, 86_400.0, "s (a day)"),
            ("robots.speed", r.speed, 1e-3, 50.0, "m/s"),
            ("robots.radius", r.radius, 1e-3, 10.0, "m"),
            ("robots.height", r.height, 0.0, 10.0, "m"),
            ("robots.top_pad_radius", r.top_pad_radius, 0.0, 10.0, "m"),
            ("robots.start_radius", r.start_radius, 0.0, size, "m (the arena size)"),
            ("robots.reversal_interval", r.reversal_interval, 1e-3, 3600.0, "s"),
            ("robots.reversal_direction", r.reversal_direction, -1.0, 1.0, "(a sign)"),
            ("robots.top_touch_angle", r.top_touch_angle, -std::f64::consts::TAU, std::f64::consts::TAU, "rad"),
            ("robots.noise_interval", r.noise_interval, 1e-3, 3600.0, "s"),
            ("robots.noise_max_heading_change", r.noise_max_heading_change, 0.0, std::f64::consts::TAU, "rad"),
            ("obstacles.circle_radius", o.circle_radius, 0.0, size, "m (the arena size)"),
            ("obstacles.speed", o.speed, 0.0, 50.0, "m/s"),
            ("obstacles.direction", o.direction, -1.0, 1.0, "(a sign)"),
            ("obstacles.body_radius", o.body_radius, 0.0, 10.0, "m"),
            ("obstacles.pole_height", o.pole_height, 0.0, 10.0, "m"),
            ("drone.start[0]", d.start[0], -size, 2.0 * size, "m (an arena size around it)"),
            ("drone.start[1]", d.start[1], -size, 2.0 * size, "m (an arena size around it)"),
            ("drone.max_horizontal_speed", d.max_horizontal_speed, 1e-3, 50.0, "m/s"),
            ("drone.max_vertical_speed", d.max_vertical_speed, 1e-3, 50.0, "m/s"),
            ("drone.max_acceleration", d.max_acceleration, 1e-3, 100.0, "m/s^2"),
            ("drone.velocity_time_constant", d.velocity_time_constant, 1e-3, 10.0, "s"),
            ("drone.position_gain", d.position_gain, 1e-3, 100.0, "1/s"),
            ("drone.radius", d.radius, 1e-3, 10.0, "m"),
            ("drone.head_block_max_altitude", d.head_block_max_altitude, 0.0, 10.0, "m"),
            ("drone.top_touch_tolerance", d.top_touch_tolerance, 0.0, 10.0, "m"),
            ("drone.max_altitude", d.max_altitude, 1e-3, 100.0, "m"),
        ];
        for (name, v, lo, hi, unit) in within {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(ModelError::BadParameter { name: name.into(), value: v.to_string(), why: format!("must be from {lo} to {hi} {unit}") });
            }
        }
        Ok(())
    }

    /// Stable 64-bit fingerprint of the rule set (FNV-1a over its JSON form), recorded in
    /// LUT files so that a table is never used with rules it was not built for.
    pub fn fingerprint(&self) -> String {
        fingerprint_of(self)
    }
}

impl DroneRules {
    fn default_vehicle() -> DroneRules {
        DroneRules {
            start: [10.0, 1.0],
            max_horizontal_speed: 3.0,
            max_vertical_speed: 1.5,
            max_acceleration: 4.0,
            velocity_time_constant: 0.2,
            position_gain: 1.5,
            radius: 0.25,
            head_block_max_altitude: 0.10,
            top_touch_tolerance: 0.03,
            max_altitude: 3.0,
        }
    }
}

/// FNV-1a 64 over the JSON serialisation of a value.
pub fn fingerprint_of<T: Serialize>(value: &T) -> String {
    let text = serde_json::to_string(value).expect("rule structs always serialise");
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in text.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_validate_and_differ() {
        for p in PresetName::ALL {
            p.rules().validate().unwrap();
        }
        assert_ne!(Rules::paper().fingerprint(), Rules::iarc().fingerprint());
        assert_eq!(Rules::paper().fingerprint(), Rules::paper().fingerprint());
    }

    #[test]
    fn top_touch_takes_a_quarter_of_a_reversal() {
        let r = Rules::paper().robots;
        assert!((r.top_touch_duration() - r.reversal_duration / 4.0).abs() < 1e-12);
    }

    #[test]
    fn bad_parameter_is_named() {
        let mut r = Rules::paper();
        r.robots.noise_duration = 9.0;
        let e = r.validate().unwrap_err().to_string();
        assert!(e.contains("robots.noise_duration"), "{e}");
    }

    /// The score counts robots in `uint8 herded` / `lost` / `stalled` (msgs/msg/GameScore.msg)
    /// and each id travels as `uint8 id`: at most 255 robots, so that all of them herded
    /// still fits; one more, or none, is refused by name.
    #[test]
    fn robot_count_fits_the_messages_uint8_id() {
        let mut r = Rules::paper();
        r.robots.count = 255;
        r.validate().unwrap();
        for n in [0, 256, 1000] {
            r.robots.count = n;
            let e = r.validate().unwrap_err().to_string();
            assert!(e.contains("robots.count") && e.contains(&n.to_string()), "{n}: {e}");
        }
    }

    #[test]
    fn unknown_preset_is_an_error() {
        assert!("mars".parse::<PresetName>().is_err());
        assert_eq!("iarc".parse::<PresetName>().unwrap(), PresetName::Iarc);
    }
}
