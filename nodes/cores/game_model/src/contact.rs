//! Drone-robot contacts from geometry alone: a top touch when the drone comes down on a
//! robot's top pad (paper eq. 6), a head touch when a robot's front meets the drone standing
//! on the ground in front of it (eq. 5), each once per entry into its area. The plant fires
//! them on the true state; the estimator expects them from the drone's odometry and its own
//! estimate of the robot, so both read contact the same way.

use nalgebra::{Vector2, Vector3};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

use crate::interfaces::{horizontal, Action};
use crate::robot::wrap_pi;
use crate::rules::Rules;

/// Which contact areas one robot's geometry is in, for one drone position.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactZones {
    /// eq. 6: within the top pad, down on the plate.
    pub top: bool,
    /// eq. 5: the drone on the ground at R1, within pi/4 of the robot's heading.
    pub head: bool,
    /// Still facing the landed drone closely (the head area is left only past this).
    near_head: bool,
}

/// The zones of a robot at `robot_pos` heading `robot_heading` for the drone at `drone`,
/// with the pad and R1 shrunk by `margin` (m): 0 for the truth; an estimate takes a
/// margin of its position error, so that it does not read a contact before the robot is
/// there.
pub fn contact_zones(rules: &Rules, drone: &Vector3<f64>, robot_pos: Vector2<f64>, robot_heading: f64, margin: f64) -> ContactZones {
    let rr = &rules.robots;
    let dr = &rules.drone;
    let head_radius = rules.head_touch_radius() - margin;
    let rel = horizontal(drone) - robot_pos;
    let d = rel.norm();
    let top = d < rr.top_pad_radius - margin && drone.z <= rr.height + dr.top_touch_tolerance;
    let bearing = wrap_pi(rel.y.atan2(rel.x) - robot_heading);
    let head = !top && drone.z <= dr.head_block_max_altitude && d <= head_radius && bearing.abs() < FRAC_PI_4;
    let near_head = d <= head_radius + 0.05 && bearing.abs() < FRAC_PI_2 && drone.z <= dr.head_block_max_altitude + 0.05;
    ContactZones { top, head, near_head }
}

/// Whether the drone at height `z` can be in any contact area (so that the areas of every
/// robot need no looking at when it is not: they are all left).
pub fn within_reach(rules: &Rules, z: f64) -> bool {
    z <= (rules.robots.height + rules.drone.top_touch_tolerance).max(rules.drone.head_block_max_altitude + 0.05)
}

/// Whether a robot is inside each area already, so that a contact fires once per entry.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ContactLatch {
    top: bool,
    head: bool,
}

impl ContactLatch {
    /// The contacts `zones` starts (at most one top and one head touch, top first), the
    /// latch updated for the next sample.
    pub fn enter(&mut self, zones: ContactZones) -> impl Iterator<Item = Action> {
        let top = zones.top && !self.top;
        let head = zones.head && !self.head;
        *self = ContactLatch { top: zones.top, head: zones.head || (self.head && zones.near_head) };
        [(top, Action::Top), (head, Action::Head)].into_iter().filter_map(|(on, a)| on.then_some(a))
    }

    /// Leaves every area (a robot out of play).
    pub fn clear(&mut self) {
        *self = ContactLatch::default();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_head_touch_fires_once_per_entry() {
        let rules = Rules::paper();
        let r1 = rules.head_touch_radius();
        let mut latch = ContactLatch::default();
        let landed = Vector3::new(10.0 + r1 - 0.01, 10.0, 0.0);
        let zones = contact_zones(&rules, &landed, Vector2::new(10.0, 10.0), 0.0, 0.0);
        assert!(zones.head && !zones.top);
        assert_eq!(latch.enter(zones).collect::<Vec<_>>(), vec![Action::Head]);
        assert_eq!(latch.enter(zones).count(), 0, "still in the area: no second touch");
        // Turning away (bearing past pi/2) leaves the area; facing it again re-enters.
        assert_eq!(latch.enter(contact_zones(&rules, &landed, Vector2::new(10.0, 10.0), 2.0, 0.0)).count(), 0);
        assert_eq!(latch.enter(zones).collect::<Vec<_>>(), vec![Action::Head]);
        // Behind the robot, or hovering: no head touch.
        assert!(!contact_zones(&rules, &landed, Vector2::new(10.0, 10.0), std::f64::consts::PI, 0.0).head);
        // An estimate with a 2 cm margin reads the contact only 2 cm later.
        assert!(!contact_zones(&rules, &landed, Vector2::new(10.0, 10.0), 0.0, 0.02).head);
        assert!(contact_zones(&rules, &landed, Vector2::new(10.02, 10.0), 0.0, 0.02).head);
        assert!(!contact_zones(&rules, &Vector3::new(landed.x, landed.y, 0.5), Vector2::new(10.0, 10.0), 0.0, 0.0).head);
    }

    #[test]
    fn out_of_reach_means_every_area_is_left() {
        for rules in [Rules::paper(), Rules::iarc()] {
            let mut z = 0.0;
            while z < 0.6 {
                if !within_reach(&rules, z) {
                    for (dx, h) in [(0.0, 0.0), (0.3, 0.0), (0.42, 0.1), (0.1, 3.0)] {
                        let zones = contact_zones(&rules, &Vector3::new(10.0 + dx, 10.0, z), Vector2::new(10.0, 10.0), h, 0.0);
                        let mut latch = ContactLatch { top: true, head: true };
                        assert_eq!(latch.enter(zones).count(), 0);
                        assert_eq!(latch, ContactLatch::default(), "z {z}: the areas are left");
                    }
                }
                z += 0.01;
            }
            assert!(within_reach(&rules, rules.robots.height) && !within_reach(&rules, 0.5));
        }
    }

    #[test]
    fn a_top_touch_is_on_the_pad_and_down_on_the_plate() {
        let rules = Rules::iarc();
        let rr = &rules.robots;
        let on = Vector3::new(10.05, 10.0, rr.height + 0.5 * rules.drone.top_touch_tolerance);
        assert!(contact_zones(&rules, &on, Vector2::new(10.0, 10.0), 1.0, 0.0).top);
        let high = Vector3::new(10.05, 10.0, rr.height + 2.0 * rules.drone.top_touch_tolerance);
        assert!(!contact_zones(&rules, &high, Vector2::new(10.0, 10.0), 1.0, 0.0).top);
        let off = Vector3::new(10.0 + rr.top_pad_radius + 0.01, 10.0, rr.height);
        assert!(!contact_zones(&rules, &off, Vector2::new(10.0, 10.0), 1.0, 0.0).top);
    }
}
