//! Obstacle robots ("wolves"): drive circles around the arena centre; stop while bumped.

use nalgebra::Vector2;

use crate::rules::{ArenaRules, ObstacleRules};

#[derive(Clone, Debug, PartialEq)]
pub struct ObstacleRobot {
    pub id: usize,
    /// Angle on its circle around the arena centre, rad.
    pub angle: f64,
    /// Stopped this step because something is in front of its bumper.
    pub stopped: bool,
}

impl ObstacleRobot {
    /// The `count` obstacle robots evenly spaced on their circle.
    pub fn start_all(rules: &ObstacleRules) -> Vec<ObstacleRobot> {
        (0..rules.count)
            .map(|id| ObstacleRobot { id, angle: std::f64::consts::TAU * id as f64 / rules.count.max(1) as f64, stopped: false })
            .collect()
    }
    pub fn position(&self, rules: &ObstacleRules, arena: &ArenaRules) -> Vector2<f64> {
        position_at_angle(rules, arena, self.angle)
    }
    /// Velocity along the circle (zero when stopped).
    pub fn velocity(&self, rules: &ObstacleRules) -> Vector2<f64> {
        if self.stopped {
            return Vector2::zeros();
        }
        velocity_at_angle(rules, self.angle)
    }
    pub fn advance(&mut self, rules: &ObstacleRules, dt: f64) {
        if !self.stopped {
            self.angle += rules.direction * rules.speed / rules.circle_radius * dt;
        }
    }
}

pub fn position_at_angle(rules: &ObstacleRules, arena: &ArenaRules, angle: f64) -> Vector2<f64> {
    let c = Vector2::new(arena.size / 2.0, arena.size / 2.0);
    c + Vector2::new(angle.cos(), angle.sin()) * rules.circle_radius
}

pub fn velocity_at_angle(rules: &ObstacleRules, angle: f64) -> Vector2<f64> {
    Vector2::new(-angle.sin(), angle.cos()) * (rules.direction * rules.speed)
}

/// Predicts an obstacle `dt` ahead from its position on the circle (noise-free).
pub fn predict_position(rules: &ObstacleRules, arena: &ArenaRules, pos: Vector2<f64>, dt: f64) -> Vector2<f64> {
    let c = Vector2::new(arena.size / 2.0, arena.size / 2.0);
    let rel = pos - c;
    let angle = rel.y.atan2(rel.x) + rules.direction * rules.speed / rules.circle_radius * dt;
    c + Vector2::new(angle.cos(), angle.sin()) * rel.norm()
}
