//! A camera-limited, anonymous detection model (issue 20, item 1): one or more cameras
//! mounted on the drone, each seeing the floor through its field of view. A robot is
//! detected only when its top is inside a camera's image, with a detection probability,
//! position noise that grows with range and toward the image's edge, false positives, and
//! occlusion by the obstacle robots' bodies and poles; targets carry **no id** (they look
//! alike), obstacle robots are told apart from them by their poles (a class, not an id).
//!
//! Frames: the world's (the arena's, z up); the body FLU; a camera's frame has z along its
//! optical axis, x to the image's right and y down (the pinhole convention).

use nalgebra::{Rotation3, UnitQuaternion, Vector2, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal, Poisson};
use serde::{Deserialize, Serialize};

use game_model::rng::{stream, SimRng, Stream};
use game_model::Rules;
pub use game_model::{CameraFootprint, CameraFrame, Detection, DetectionClass};

/// A camera less than this above the plane of a footprint has none, m.
pub const MIN_HEIGHT_ABOVE_PLANE: f64 = 0.1;

/// One camera on the drone.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CameraMount {
    /// Position on the body (FLU), m.
    pub position: [f64; 3],
    /// Pitch of the optical axis below the body's x axis, deg (90: straight down).
    pub tilt_deg: f64,
    /// Rotation of the camera about the body's z axis, deg (0: looking forward when tilted).
    pub pan_deg: f64,
    /// Full horizontal and vertical fields of view, deg.
    pub hfov_deg: f64,
    pub vfov_deg: f64,
}

/// The camera sensor's settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraParams {
    pub cameras: Vec<CameraMount>,
    /// Chance that a robot in view (and not occluded) is detected in a frame.
    pub detection_probability: f64,
    /// Position noise at 1 m range in the image's centre, m; it grows linearly with range and
    /// by (1 + `edge_growth` r^2), r the distance from the image centre (1 at a corner).
    pub sigma_at_1m: f64,
    pub edge_growth: f64,
    /// Expected false positives per camera and frame, spread uniformly over its footprint.
    pub false_positives: f64,
    /// Detections beyond this range are not made, m.
    pub max_range_m: f64,
}

impl Default for CameraParams {
    fn default() -> Self {
        CameraParams {
            // A ring of wide lenses (each about a GoPro's linear mode, 92 x 61 deg): one
            // looking down under the body's centre, four looking out (forward, left, back,
            // right) tilted 35 deg below the horizon, which together see all round the
            // drone out to max_range_m (our choice of rig, for a sensor that can find the
            // robots of a 20 m arena; `down_only` is the single downward camera).
            cameras: std::iter::once(CameraMount::down()).chain([0.0, 90.0, 180.0, 270.0].map(CameraMount::side)).collect(),
            detection_probability: 0.9,
            sigma_at_1m: 0.03,
            edge_growth: 1.0,
            false_positives: 0.05,
            max_range_m: 8.0,
        }
    }
}

impl CameraMount {
    /// Looking straight down under the body's centre.
    pub fn down() -> CameraMount {
        CameraMount { position: [0.0, 0.0, -0.05], tilt_deg: 90.0, pan_deg: 0.0, hfov_deg: 92.0, vfov_deg: 61.0 }
    }
    /// Looking out at `pan_deg` about the body's z axis (0: forward), 35 deg down, 0.1 m
    /// from the centre.
    pub fn side(pan_deg: f64) -> CameraMount {
        let (s, c) = pan_deg.to_radians().sin_cos();
        CameraMount { position: [0.1 * c, 0.1 * s, -0.03], tilt_deg: 35.0, pan_deg, hfov_deg: 92.0, vfov_deg: 61.0 }
    }
}

impl CameraParams {
    /// The default settings with the downward camera only.
    pub fn down_only() -> CameraParams {
        CameraParams { cameras: vec![CameraMount::down()], ..CameraParams::default() }
    }

    pub fn validate(&self) -> Result<(), String> {
        if self.cameras.is_empty() || self.cameras.len() > 16 {
            return Err(format!("camera.cameras: 1 to 16 cameras (got {})", self.cameras.len()));
        }
        for (i, c) in self.cameras.iter().enumerate() {
            if c.position.iter().chain([&c.tilt_deg, &c.pan_deg]).any(|x| !x.is_finite()) {
                return Err(format!("camera.cameras[{i}]: position, tilt_deg and pan_deg must be finite"));
            }
            for (name, v) in [("hfov_deg", c.hfov_deg), ("vfov_deg", c.vfov_deg)] {
                if !(v.is_finite() && v > 0.0 && v < 170.0) {
                    return Err(format!("camera.cameras[{i}].{name} must be in (0, 170) deg (got {v})"));
                }
            }
        }
        if !(0.0..=1.0).contains(&self.detection_probability) {
            return Err(format!("camera.detection_probability must be in [0, 1] (got {})", self.detection_probability));
        }
        for (name, v) in [("sigma_at_1m", self.sigma_at_1m), ("edge_growth", self.edge_growth), ("false_positives", self.false_positives)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("camera.{name} must be a number >= 0 (got {v})"));
            }
        }
        if !(self.max_range_m.is_finite() && self.max_range_m > 0.0) {
            return Err(format!("camera.max_range_m must be positive (got {})", self.max_range_m));
        }
        Ok(())
    }
}

/// A robot as the camera model sees it: where, how tall, of what class.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Seen {
    pub pos: Vector2<f64>,
    pub class: DetectionClass,
}

/// The camera sensor.
pub struct CameraSensor {
    params: CameraParams,
    rng: SimRng,
}

/// A camera's pose in the world: its position and the rotation from the camera frame.
fn camera_pose(mount: &CameraMount, drone_pos: &Vector3<f64>, attitude: &UnitQuaternion<f64>) -> (Vector3<f64>, Rotation3<f64>) {
    // Camera frame (x right, y down, z forward) to a body-aligned frame looking along body
    // x: z_cam = x_body, x_cam = -y_body, y_cam = -z_body.
    let base = Rotation3::from_matrix_unchecked(nalgebra::Matrix3::new(0.0, 0.0, 1.0, -1.0, 0.0, 0.0, 0.0, -1.0, 0.0));
    let mount_rot = Rotation3::from_axis_angle(&Vector3::z_axis(), mount.pan_deg.to_radians()) * Rotation3::from_axis_angle(&Vector3::y_axis(), mount.tilt_deg.to_radians());
    let r = attitude.to_rotation_matrix() * mount_rot * base;
    (drone_pos + attitude * Vector3::from(mount.position), r)
}

impl CameraSensor {
    pub fn new(params: CameraParams, seed: u64) -> CameraSensor {
        CameraSensor { params, rng: stream(seed, Stream::Sensor, 1) }
    }

    pub fn params(&self) -> &CameraParams {
        &self.params
    }

    /// Where a world point falls in camera `i`'s image: normalised coordinates (each in
    /// [-1, 1] inside the image) and the range, if it is in front of the camera.
    pub fn project(&self, i: usize, drone_pos: &Vector3<f64>, attitude: &UnitQuaternion<f64>, p: &Vector3<f64>) -> Option<(Vector2<f64>, f64)> {
        let m = &self.params.cameras[i];
        let (c, r) = camera_pose(m, drone_pos, attitude);
        let q = r.inverse() * (p - c);
        if q.z <= 1e-6 {
            return None;
        }
        let u = (q.x / q.z) / (m.hfov_deg.to_radians() / 2.0).tan();
        let v = (q.y / q.z) / (m.vfov_deg.to_radians() / 2.0).tan();
        Some((Vector2::new(u, v), (p - c).norm()))
    }

    /// Camera `i`'s footprint on the floor plane at height `z`: where its image corners'
    /// rays meet it (a corner looking above the horizon is cut at `max_range_m`).
    pub fn footprint(&self, i: usize, drone_pos: &Vector3<f64>, attitude: &UnitQuaternion<f64>, z: f64) -> [Vector2<f64>; 4] {
        let m = &self.params.cameras[i];
        let (c, r) = camera_pose(m, drone_pos, attitude);
        let (tx, ty) = ((m.hfov_deg.to_radians() / 2.0).tan(), (m.vfov_deg.to_radians() / 2.0).tan());
        let mut out = [Vector2::zeros(); 4];
        if c.z - z < MIN_HEIGHT_ABOVE_PLANE {
            // At the plane (the drone landed beside a robot) the camera sees no floor: an
            // empty footprint (every corner at the camera), inside which nothing is.
            return [c.xy(); 4];
        }
        for (k, (sx, sy)) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)].into_iter().enumerate() {
            let d = r * Vector3::new(sx * tx, sy * ty, 1.0).normalize();
            let s = if d.z < -1e-9 { ((z - c.z) / d.z).min(self.params.max_range_m) } else { self.params.max_range_m };
            out[k] = (c + d * s).xy();
        }
        out
    }

    /// A whole frame: what [`CameraSensor::observe`] detects, and each camera's footprint
    /// on the plane of the robots' tops.
    pub fn frame(&mut self, rules: &Rules, t: f64, drone_pos: &Vector3<f64>, attitude: &UnitQuaternion<f64>, seen: &[Seen]) -> CameraFrame {
        let detections = self.observe(rules, t, drone_pos, attitude, seen);
        let footprints = (0..self.params.cameras.len()).map(|i| CameraFootprint { corners: self.footprint(i, drone_pos, attitude, rules.robots.height) }).collect();
        CameraFrame { t, detections, footprints }
    }

    /// Whether the line of sight from the camera at `c` to the point `p` passes through an
    /// obstacle robot's body (a cylinder of its body radius up to its pole's height), other
    /// than one standing at `p` itself.
    fn occluded(rules: &Rules, c: &Vector3<f64>, p: &Vector3<f64>, obstacles: &[Vector2<f64>]) -> bool {
        let or = &rules.obstacles;
        obstacles.iter().any(|o| {
            if (o - p.xy()).norm() < 1e-6 {
                return false;
            }
            // The closest approach of the segment's horizontal projection to the pole, and
            // the sight line's height there.
            let (a, b) = (c.xy(), p.xy());
            let ab = b - a;
            let len2 = ab.norm_squared();
            let s = if len2 > 0.0 { ((o - a).dot(&ab) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let closest = a + ab * s;
            let height = c.z + (p.z - c.z) * s;
            (closest - o).norm() < or.body_radius && height < or.pole_height && s > 0.0 && s < 1.0
        })
    }

    /// A frame at time `t` of the robots `seen` (targets and obstacle robots, the truth)
    /// from the drone at `drone_pos` with `attitude`.
    pub fn observe(&mut self, rules: &Rules, t: f64, drone_pos: &Vector3<f64>, attitude: &UnitQuaternion<f64>, seen: &[Seen]) -> Vec<Detection> {
        let p = &self.params;
        let obstacles: Vec<Vector2<f64>> = seen.iter().filter(|s| s.class == DetectionClass::Obstacle).map(|s| s.pos).collect();
        let mut out = Vec::new();
        for i in 0..p.cameras.len() {
            let (c, _) = camera_pose(&p.cameras[i], drone_pos, attitude);
            for s in seen {
                // A robot is seen by its top (the obstacle robots' bodies are as tall).
                let world = Vector3::new(s.pos.x, s.pos.y, rules.robots.height);
                let Some((uv, range)) = self.project(i, drone_pos, attitude, &world) else { continue };
                if uv.x.abs() > 1.0 || uv.y.abs() > 1.0 || range > p.max_range_m {
                    continue;
                }
                if s.class == DetectionClass::Target && Self::occluded(rules, &c, &world, &obstacles) {
                    continue;
                }
                if self.rng.gen::<f64>() >= p.detection_probability {
                    continue;
                }
                let sigma = p.sigma_at_1m * range * (1.0 + p.edge_growth * uv.norm_squared() / 2.0);
                let n = Normal::new(0.0, sigma.max(0.0)).expect("sigma >= 0");
                let pos = s.pos + Vector2::new(n.sample(&mut self.rng), n.sample(&mut self.rng));
                out.push(Detection { t, pos, class: s.class, camera: i as u8, sigma });
            }
            if p.false_positives > 0.0 {
                let k = Poisson::new(p.false_positives).expect("a positive mean").sample(&mut self.rng) as usize;
                let fp = self.footprint(i, drone_pos, attitude, rules.robots.height);
                for _ in 0..k {
                    // Uniform in the footprint quadrilateral: two triangles by area.
                    let (a, b, c2, d) = (fp[0], fp[1], fp[2], fp[3]);
                    let area = |p: Vector2<f64>, q: Vector2<f64>, r: Vector2<f64>| ((q - p).perp(&(r - p))).abs() / 2.0;
                    let (t1, t2) = (area(a, b, c2), area(a, c2, d));
                    let (p0, p1, p2) = if self.rng.gen::<f64>() * (t1 + t2) < t1 { (a, b, c2) } else { (a, c2, d) };
                    let (mut r1, mut r2): (f64, f64) = (self.rng.gen(), self.rng.gen());
                    if r1 + r2 > 1.0 {
                        r1 = 1.0 - r1;
                        r2 = 1.0 - r2;
                    }
                    let pos = p0 + (p1 - p0) * r1 + (p2 - p0) * r2;
                    out.push(Detection { t, pos, class: DetectionClass::Target, camera: i as u8, sigma: p.sigma_at_1m * (c.z - rules.robots.height).max(0.1) });
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn level() -> UnitQuaternion<f64> {
        UnitQuaternion::identity()
    }

    /// The downward camera's footprint at altitude h is 2 h tan(fov / 2) on a side, centred
    /// under the drone; a robot inside is seen, one outside is not.
    #[test]
    fn the_footprint_grows_with_altitude_and_only_what_is_in_it_is_seen() {
        let rules = Rules::iarc();
        let p = CameraParams { false_positives: 0.0, detection_probability: 1.0, ..CameraParams::down_only() };
        let mut cam = CameraSensor::new(p.clone(), 1);
        for h in [1.0, 2.0, 3.0] {
            let drone = Vector3::new(10.0, 10.0, h);
            let fp = cam.footprint(0, &drone, &level(), rules.robots.height);
            let depth = h - 0.05 - rules.robots.height;
            let (w, l) = ((fp[1] - fp[0]).norm(), (fp[2] - fp[1]).norm());
            let (ew, el) = (2.0 * depth * (p.cameras[0].hfov_deg.to_radians() / 2.0).tan(), 2.0 * depth * (p.cameras[0].vfov_deg.to_radians() / 2.0).tan());
            assert!((w - ew).abs() < 1e-9 && (l - el).abs() < 1e-9, "h {h}: {w} x {l}, expected {ew} x {el}");
            let centre = fp.iter().fold(Vector2::zeros(), |a, b| a + b) / 4.0;
            assert!((centre - drone.xy()).norm() < 1e-9);
            // The image's width lies across the body (y), its height along it (x).
            let inside = Seen { pos: drone.xy() + Vector2::new(0.4 * el / 2.0, 0.9 * ew / 2.0), class: DetectionClass::Target };
            let outside = Seen { pos: drone.xy() + Vector2::new(0.0, 1.1 * ew / 2.0), class: DetectionClass::Target };
            let d = cam.observe(&rules, 1.0, &drone, &level(), &[inside, outside]);
            assert_eq!(d.len(), 1, "h {h}: {d:?}");
            assert!((d[0].pos - inside.pos).norm() < 6.0 * d[0].sigma);
        }
    }

    /// A tilted body moves the footprint: pitching nose down 20 deg (accelerating forward)
    /// turns the belly, and the downward camera, backward.
    #[test]
    fn the_footprint_follows_the_attitude() {
        let rules = Rules::iarc();
        let cam = CameraSensor::new(CameraParams::down_only(), 1);
        let drone = Vector3::new(10.0, 10.0, 2.0);
        let level_fp = cam.footprint(0, &drone, &level(), rules.robots.height);
        let nose_down = UnitQuaternion::from_euler_angles(0.0, 20f64.to_radians(), 0.0);
        let tilted = cam.footprint(0, &drone, &nose_down, rules.robots.height);
        let c = |fp: &[Vector2<f64>; 4]| fp.iter().fold(Vector2::zeros(), |a, b| a + b) / 4.0;
        assert!(c(&tilted).x < c(&level_fp).x - 0.3, "{:?} against {:?}", c(&tilted), c(&level_fp));
        assert!((c(&tilted).y - c(&level_fp).y).abs() < 1e-9);
    }

    /// Detections carry no id, their noise grows toward the image's edge, an obstacle robot
    /// between the camera and a target hides it, and false positives come at their rate.
    #[test]
    fn noise_occlusion_and_false_positives() {
        let rules = Rules::iarc();
        let mut cam = CameraSensor::new(CameraParams { false_positives: 0.0, detection_probability: 1.0, ..CameraParams::down_only() }, 3);
        let drone = Vector3::new(10.0, 10.0, 2.5);
        let centre = Seen { pos: drone.xy(), class: DetectionClass::Target };
        let edge = Seen { pos: drone.xy() + Vector2::new(0.0, 2.0), class: DetectionClass::Target };
        let d = cam.observe(&rules, 1.0, &drone, &level(), &[centre, edge]);
        assert_eq!(d.len(), 2);
        assert!(d[1].sigma > 1.3 * d[0].sigma, "{d:?}");
        // An obstacle robot's pole between a low, tilted camera's view and a target.
        let mut side = CameraParams { false_positives: 0.0, detection_probability: 1.0, ..CameraParams::down_only() };
        side.cameras[0].tilt_deg = 30.0;
        let mut cam = CameraSensor::new(side, 3);
        let drone = Vector3::new(5.0, 10.0, 1.0);
        let target = Seen { pos: Vector2::new(8.0, 10.0), class: DetectionClass::Target };
        let pole = Seen { pos: Vector2::new(6.5, 10.0), class: DetectionClass::Obstacle };
        let seen = cam.observe(&rules, 1.0, &drone, &level(), &[target]);
        assert_eq!(seen.iter().filter(|d| d.class == DetectionClass::Target).count(), 1);
        let hidden = cam.observe(&rules, 1.0, &drone, &level(), &[target, pole]);
        assert_eq!(hidden.iter().filter(|d| d.class == DetectionClass::Target).count(), 0, "{hidden:?}");
        assert_eq!(hidden.iter().filter(|d| d.class == DetectionClass::Obstacle).count(), 1);
        // False positives: about the expected count per frame, all inside the footprint.
        let mut cam = CameraSensor::new(CameraParams { false_positives: 0.5, detection_probability: 1.0, ..CameraParams::down_only() }, 4);
        let drone = Vector3::new(10.0, 10.0, 2.0);
        let fp = cam.footprint(0, &drone, &level(), rules.robots.height);
        let (lo, hi) = (fp.iter().fold(Vector2::repeat(f64::INFINITY), |a, b| a.inf(b)), fp.iter().fold(Vector2::repeat(f64::NEG_INFINITY), |a, b| a.sup(b)));
        let mut n = 0;
        for k in 0..2000 {
            for d in cam.observe(&rules, k as f64, &drone, &level(), &[]) {
                assert!(d.pos.x >= lo.x - 1e-9 && d.pos.x <= hi.x + 1e-9 && d.pos.y >= lo.y - 1e-9 && d.pos.y <= hi.y + 1e-9, "{d:?}");
                n += 1;
            }
        }
        // Poisson(0.5) over 2000 frames: 1000 expected, sd about 32.
        assert!((850..1150).contains(&n), "{n}");
    }

    #[test]
    fn bad_settings_are_named() {
        let mut p = CameraParams::down_only();
        p.cameras[0].hfov_deg = 180.0;
        assert!(p.validate().unwrap_err().contains("hfov_deg"));
        assert!(CameraParams { detection_probability: 1.5, ..CameraParams::down_only() }.validate().unwrap_err().contains("detection_probability"));
        assert!(CameraParams { cameras: vec![], ..CameraParams::down_only() }.validate().unwrap_err().contains("1 to 16 cameras"));
        let many = CameraParams { cameras: vec![CameraParams::default().cameras[0].clone(); 17], ..CameraParams::down_only() };
        assert!(many.validate().unwrap_err().contains("got 17"));
    }
}
