//! `/arena/markers`: the arena as `visualization_msgs/MarkerArray` for Foxglove and RViz: the
//! arena square and its green edge, each ground robot (body coloured by status, arrow along
//! its heading, id label), the obstacle robots (cylinders as tall as their poles), the drone
//! (coloured by flight phase) and a line to its current target with the phase and action.
//! Built from what the estimator knows and the planner reports, so it shows the system's
//! belief, not the simulator's truth.

use game_model::Rules;
use shepherd_msgs::builtin_interfaces::msg::Duration;
use shepherd_msgs::geometry_msgs::msg::{Point, Pose, Quaternion, Vector3};
use shepherd_msgs::shepherd_msgs::msg as sm;
use shepherd_msgs::std_msgs::msg::ColorRGBA;
use shepherd_msgs::visualization_msgs::msg::{Marker, MarkerArray};

const WHITE: ColorRGBA = ColorRGBA { r: 1.0, g: 1.0, b: 1.0, a: 1.0 };
const GREEN: ColorRGBA = ColorRGBA { r: 0.1, g: 0.85, b: 0.2, a: 1.0 };
const RED: ColorRGBA = ColorRGBA { r: 0.9, g: 0.15, b: 0.1, a: 1.0 };
const GREY: ColorRGBA = ColorRGBA { r: 0.5, g: 0.5, b: 0.5, a: 1.0 };
const ORANGE: ColorRGBA = ColorRGBA { r: 1.0, g: 0.6, b: 0.0, a: 1.0 };
const OBSTACLE: ColorRGBA = ColorRGBA { r: 0.55, g: 0.35, b: 0.8, a: 0.9 };

/// Marker namespaces, one per kind of thing drawn.
pub const NAMESPACES: [&str; 7] = ["arena", "robots", "robot_headings", "robot_ids", "obstacles", "drone", "target"];

fn point(x: f64, y: f64, z: f64) -> Point {
    Point { x, y, z }
}

fn yaw_quaternion(yaw: f64) -> Quaternion {
    let (s, c) = (yaw / 2.0).sin_cos();
    Quaternion { x: 0.0, y: 0.0, z: s, w: c }
}

fn marker(state: &sm::ArenaState, ns: &str, id: i32, kind: i32, position: Point, scale: [f64; 3], color: ColorRGBA) -> Marker {
    Marker {
        header: state.header.clone(),
        ns: ns.into(),
        id,
        r#type: kind,
        action: Marker::ADD,
        pose: Pose { position, orientation: yaw_quaternion(0.0) },
        scale: Vector3 { x: scale[0], y: scale[1], z: scale[2] },
        color,
        lifetime: Duration { sec: 0, nanosec: 0 },
        frame_locked: false,
        ..Marker::default()
    }
}

fn status_color(status: u8) -> ColorRGBA {
    match status {
        sm::RobotState::STATUS_HERDED => GREEN,
        sm::RobotState::STATUS_LOST => GREY,
        sm::RobotState::STATUS_STALLED => ORANGE,
        _ => RED,
    }
}

/// Colour of the drone in each flight phase: idle white, cruise blue, track yellow, approach magenta.
pub fn phase_color(phase: u8) -> ColorRGBA {
    match phase {
        sm::PlannerStatus::PHASE_CRUISE => ColorRGBA { r: 0.2, g: 0.5, b: 1.0, a: 1.0 },
        sm::PlannerStatus::PHASE_TRACK => ColorRGBA { r: 1.0, g: 0.9, b: 0.1, a: 1.0 },
        sm::PlannerStatus::PHASE_APPROACH => ColorRGBA { r: 1.0, g: 0.2, b: 0.9, a: 1.0 },
        _ => WHITE,
    }
}

fn phase_name(phase: u8) -> &'static str {
    match phase {
        sm::PlannerStatus::PHASE_CRUISE => "cruise",
        sm::PlannerStatus::PHASE_TRACK => "track",
        sm::PlannerStatus::PHASE_APPROACH => "approach",
        _ => "idle",
    }
}

fn action_name(action: u8) -> &'static str {
    match action {
        sm::Decision::ACTION_HEAD => "land in front",
        sm::Decision::ACTION_TOP => "touch top",
        _ => "none",
    }
}

/// The arena's border and its green edge (namespace "arena"), stamped like `state`.
fn arena_outline(rules: &Rules, state: &sm::ArenaState) -> Vec<Marker> {
    let s = rules.arena.size;
    let mut border = marker(state, "arena", 0, Marker::LINE_STRIP, point(0.0, 0.0, 0.0), [0.08, 0.0, 0.0], WHITE);
    border.points = vec![point(0.0, 0.0, 0.0), point(s, 0.0, 0.0), point(s, s, 0.0), point(0.0, s, 0.0), point(0.0, 0.0, 0.0)];
    let mut green = marker(state, "arena", 1, Marker::LINE_LIST, point(0.0, 0.0, 0.0), [0.25, 0.0, 0.0], GREEN);
    green.points = vec![point(0.0, 0.0, 0.01), point(s, 0.0, 0.01)];
    vec![border, green]
}

/// What never moves (the arena's outline in `map`), for the latched `arena/static_markers`:
/// published once, it reaches every viewer that joins later.
pub fn static_markers(rules: &Rules) -> MarkerArray {
    let state = sm::ArenaState { header: shepherd_msgs::std_msgs::msg::Header { frame_id: crate::convert::FRAME.into(), ..Default::default() }, ..Default::default() };
    MarkerArray { markers: arena_outline(rules, &state).into_iter().map(|m| Marker { frame_locked: true, ..m }).collect() }
}

/// The markers of one arena state and the planner's latest status.
pub fn arena_markers(rules: &Rules, state: &sm::ArenaState, status: Option<&sm::PlannerStatus>) -> MarkerArray {
    let mut out = arena_outline(rules, state);
    let r = rules.robots.radius;
    for robot in &state.robots {
        let id = i32::from(robot.id);
        let color = status_color(robot.status);
        out.push(marker(state, "robots", id, Marker::CYLINDER, point(robot.x, robot.y, rules.robots.height / 2.0), [2.0 * r, 2.0 * r, rules.robots.height], color));
        let mut arrow = marker(state, "robot_headings", id, Marker::ARROW, point(robot.x, robot.y, rules.robots.height + 0.02), [2.0 * r, 0.08, 0.08], WHITE);
        arrow.pose.orientation = yaw_quaternion(robot.heading);
        out.push(arrow);
        let mut label = marker(state, "robot_ids", id, Marker::TEXT_VIEW_FACING, point(robot.x, robot.y, rules.robots.height + 0.4), [0.0, 0.0, 0.35], WHITE);
        label.text = robot.id.to_string();
        out.push(label);
    }
    let h = rules.obstacles.pole_height;
    let b = rules.obstacles.body_radius;
    for o in &state.obstacles {
        out.push(marker(state, "obstacles", i32::from(o.id), Marker::CYLINDER, point(o.x, o.y, h / 2.0), [2.0 * b, 2.0 * b, h], OBSTACLE));
    }
    let phase = status.map_or(sm::PlannerStatus::PHASE_IDLE, |st| st.phase);
    let d = &state.drone_position;
    let mut drone = marker(state, "drone", 0, Marker::SPHERE, d.clone(), [0.6, 0.6, 0.2], phase_color(phase));
    drone.pose.orientation = yaw_quaternion(state.drone_yaw);
    out.push(drone);
    let target = status.filter(|st| st.has_target).and_then(|st| state.robots.iter().find(|r| r.id == st.target).map(|r| (st, r)));
    match target {
        Some((st, robot)) => {
            let mut line = marker(state, "target", 0, Marker::LINE_LIST, point(0.0, 0.0, 0.0), [0.05, 0.0, 0.0], phase_color(st.phase));
            line.points = vec![d.clone(), point(robot.x, robot.y, rules.robots.height)];
            out.push(line);
            let mut text = marker(state, "target", 1, Marker::TEXT_VIEW_FACING, point(d.x, d.y, d.z + 0.6), [0.0, 0.0, 0.4], WHITE);
            text.text = format!("{} -> robot {}: {}", phase_name(st.phase), st.target, action_name(st.action));
            out.push(text);
        }
        None => {
            for id in 0..2 {
                let mut gone = marker(state, "target", id, Marker::LINE_LIST, point(0.0, 0.0, 0.0), [0.0; 3], WHITE);
                gone.action = Marker::DELETE;
                out.push(gone);
            }
        }
    }
    MarkerArray { markers: out }
}

#[cfg(test)]
mod tests {
    use super::*;
    use game_model::PresetName;

    fn state() -> sm::ArenaState {
        let mut s = sm::ArenaState::default();
        s.header.frame_id = "map".into();
        s.robots = (0..3u8).map(|id| sm::RobotState { id, x: 5.0 + f64::from(id), y: 7.0, heading: std::f64::consts::FRAC_PI_2, status: id, ..Default::default() }).collect();
        s.obstacles = vec![sm::ObstacleState { id: 0, x: 10.0, y: 15.0, ..Default::default() }];
        s.drone_position = Point { x: 3.0, y: 4.0, z: 2.0 };
        s
    }

    #[test]
    fn every_robot_and_obstacle_is_drawn_where_the_state_puts_it() {
        let rules = PresetName::Paper.rules();
        let m = arena_markers(&rules, &state(), None);
        let body = |id: i32| m.markers.iter().find(|k| k.ns == "robots" && k.id == id).unwrap();
        assert_eq!((body(2).pose.position.x, body(2).pose.position.y), (7.0, 7.0));
        assert_eq!(body(1).color, GREEN, "status herded is green");
        let arrow = m.markers.iter().find(|k| k.ns == "robot_headings" && k.id == 0).unwrap();
        // A heading of pi/2 (north) is a quarter turn about z.
        assert!((arrow.pose.orientation.z - (0.5f64).sqrt()).abs() < 1e-12 && (arrow.pose.orientation.w - (0.5f64).sqrt()).abs() < 1e-12);
        assert_eq!(m.markers.iter().filter(|k| k.ns == "obstacles").count(), 1);
        let green = m.markers.iter().find(|k| k.ns == "arena" && k.id == 1).unwrap();
        assert!(green.points.iter().all(|p| p.y == 0.0) && green.points[1].x == rules.arena.size, "the green edge is y = 0");
        // No target: the target markers are deleted, not left stale.
        assert!(m.markers.iter().filter(|k| k.ns == "target").all(|k| k.action == Marker::DELETE));
        // Unique (ns, id) pairs, or Foxglove would overwrite one marker with another.
        let mut keys: Vec<(String, i32)> = m.markers.iter().map(|k| (k.ns.clone(), k.id)).collect();
        keys.sort();
        let n = keys.len();
        keys.dedup();
        assert_eq!(keys.len(), n);
        assert!(m.markers.iter().all(|k| NAMESPACES.contains(&k.ns.as_str()) && k.header.frame_id == "map"));
    }

    #[test]
    fn the_target_line_joins_the_drone_to_the_planners_target() {
        let rules = PresetName::Paper.rules();
        let st = sm::PlannerStatus { phase: sm::PlannerStatus::PHASE_TRACK, has_target: true, target: 2, action: sm::Decision::ACTION_TOP, ..Default::default() };
        let m = arena_markers(&rules, &state(), Some(&st));
        let line = m.markers.iter().find(|k| k.ns == "target" && k.id == 0).unwrap();
        assert_eq!(line.action, Marker::ADD);
        assert_eq!((line.points[0].x, line.points[1].x, line.points[1].y), (3.0, 7.0, 7.0));
        let text = m.markers.iter().find(|k| k.ns == "target" && k.id == 1).unwrap();
        assert_eq!(text.text, "track -> robot 2: touch top");
        let drone = m.markers.iter().find(|k| k.ns == "drone").unwrap();
        assert_eq!(drone.color, phase_color(sm::PlannerStatus::PHASE_TRACK));
        // A target the estimator does not list draws no line.
        let st = sm::PlannerStatus { target: 9, ..st };
        let m = arena_markers(&rules, &state(), Some(&st));
        assert!(m.markers.iter().filter(|k| k.ns == "target").all(|k| k.action == Marker::DELETE));
    }
}
