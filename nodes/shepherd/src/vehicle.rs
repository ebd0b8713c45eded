//! `shepherd vehicle`: the rigid-body quadrotor on its own, for cross-checks against another
//! simulator (tests/interop/rotorpy_check.py). `fly` integrates a flight given as JSON (rotor
//! speed commands open loop, or setpoints through the on-board controller); `serve` runs the
//! on-board controller alone, one JSON line in (the body's state and a setpoint), one out
//! (rotor speed commands), so another simulator's body can be flown by our controller.
//!
//! A state is `{"pos": [x, y, z], "vel": [..], "att_xyzw": [x, y, z, w], "rates": [..],
//! "rotors": [w1, w2, w3, w4]}`: world frame z up, body FLU, the attitude body to world,
//! body rates, rotor speeds in rad/s in PX4's motor order.

use std::io::{BufRead, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use game_model::TrajectorySetpoint;
use sim_plant::quadrotor::{fly_closed_loop, fly_open_loop, Controller, QuadrotorParams, RigidState};

use crate::cli::{VehicleFlyArgs, VehicleServeArgs};

#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateJson {
    pub pos: [f64; 3],
    pub vel: [f64; 3],
    pub att_xyzw: [f64; 4],
    pub rates: [f64; 3],
    pub rotors: [f64; 4],
}

impl StateJson {
    fn of(s: &RigidState) -> StateJson {
        let q = s.att.quaternion();
        StateJson { pos: s.pos.into(), vel: s.vel.into(), att_xyzw: [q.i, q.j, q.k, q.w], rates: s.rates.into(), rotors: s.rotors }
    }

    fn state(&self, what: &str) -> Result<RigidState> {
        let all = self.pos.iter().chain(&self.vel).chain(&self.att_xyzw).chain(&self.rates).chain(&self.rotors);
        if let Some(x) = all.clone().find(|x| !x.is_finite()) {
            bail!("{what}: every number must be finite (got {x})");
        }
        let [x, y, z, w] = self.att_xyzw;
        let n = (x * x + y * y + z * z + w * w).sqrt();
        if (n - 1.0).abs() > 1e-6 {
            bail!("{what}: att_xyzw must be a unit quaternion (its norm is {n})");
        }
        Ok(RigidState {
            pos: Vector3::from(self.pos),
            vel: Vector3::from(self.vel),
            att: UnitQuaternion::new_normalize(Quaternion::new(w, x, y, z)),
            rates: Vector3::from(self.rates),
            rotors: self.rotors,
        })
    }
}

/// A setpoint as JSON: a missing (null) field is not controlled.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SetpointJson {
    pub position: [Option<f64>; 3],
    pub velocity: [Option<f64>; 3],
    pub yaw: Option<f64>,
}

impl SetpointJson {
    fn setpoint(&self) -> TrajectorySetpoint {
        TrajectorySetpoint { t: 0.0, position: self.position, velocity: self.velocity, yaw: self.yaw }
    }
}

/// A flight for `shepherd vehicle fly`: `rotors` (one command per step, open loop) or
/// `setpoints` (one per step, through the on-board controller), not both.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flight {
    /// Step, s.
    pub h: f64,
    pub initial: StateJson,
    #[serde(default)]
    pub rotors: Option<Vec<[f64; 4]>>,
    #[serde(default)]
    pub setpoints: Option<Vec<SetpointJson>>,
}

#[derive(Serialize)]
struct FlightOut {
    h: f64,
    /// The state after each step, the initial one first.
    states: Vec<StateJson>,
}

fn airframe(file: Option<&Path>) -> Result<QuadrotorParams> {
    let p = match file {
        Some(f) => {
            let text = std::fs::read_to_string(f).with_context(|| format!("airframe file {}", f.display()))?;
            serde_yaml::from_str::<QuadrotorParams>(&text).with_context(|| format!("airframe file {} (the plant's quadrotor group: shepherd vehicle airframe prints one)", f.display()))?
        }
        None => QuadrotorParams::x500(),
    };
    p.check().map_err(anyhow::Error::msg)?;
    Ok(p)
}

fn step_size(h: f64) -> Result<f64> {
    if !(h.is_finite() && h > 0.0 && h <= 0.02) {
        bail!("h must be a step in (0, 0.02] s (got {h})");
    }
    Ok(h)
}

/// `shepherd vehicle fly`.
pub fn fly(a: VehicleFlyArgs) -> Result<()> {
    let p = airframe(a.airframe.as_deref())?;
    let rules = a.rules.rules()?.drone;
    let text = read_input(&a.flight)?;
    let f: Flight = serde_json::from_str(&text).with_context(|| format!("flight {}", a.flight.display()))?;
    let h = step_size(f.h)?;
    let initial = f.initial.state("initial")?;
    let states = match (&f.rotors, &f.setpoints) {
        (Some(r), None) => {
            if let Some(x) = r.iter().flatten().find(|x| !x.is_finite()) {
                bail!("rotors: every command must be finite (got {x})");
            }
            fly_open_loop(&p, initial, r, h)
        }
        (None, Some(sp)) => fly_closed_loop(&p, &rules, initial, &sp.iter().map(SetpointJson::setpoint).collect::<Vec<_>>(), h),
        _ => bail!("a flight gives either rotors (open loop) or setpoints (closed loop), one of them"),
    };
    let out = FlightOut { h, states: states.iter().map(StateJson::of).collect() };
    println!("{}", serde_json::to_string(&out)?);
    Ok(())
}

fn read_input(path: &PathBuf) -> Result<String> {
    if path.as_os_str() == "-" {
        let mut s = String::new();
        std::io::Read::read_to_string(&mut std::io::stdin(), &mut s)?;
        Ok(s)
    } else {
        std::fs::read_to_string(path).with_context(|| format!("flight file {}", path.display()))
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ServeIn {
    h: f64,
    state: StateJson,
    setpoint: SetpointJson,
}

#[derive(Serialize)]
struct ServeOut {
    rotors: Option<[f64; 4]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    error: Option<String>,
}

/// `shepherd vehicle serve`: one controller, its integrators carried from line to line. A
/// bad line is answered with an error naming it (and no command); the next goes on.
pub fn serve(a: VehicleServeArgs) -> Result<()> {
    let p = airframe(a.airframe.as_deref())?;
    let rules = a.rules.rules()?.drone;
    let mut ctrl = Controller::new(&p);
    let stdin = std::io::stdin();
    let mut out = std::io::stdout().lock();
    for (n, line) in stdin.lock().lines().enumerate() {
        let line = line?;
        if line.trim().is_empty() {
            continue;
        }
        let answer = serde_json::from_str::<ServeIn>(&line)
            .map_err(|e| anyhow::anyhow!("line {}: {e}", n + 1))
            .and_then(|m| {
                let h = step_size(m.h).with_context(|| format!("line {}", n + 1))?;
                let s = m.state.state(&format!("line {}: state", n + 1))?;
                Ok(ctrl.command(&p, &rules, &s, &m.setpoint.setpoint(), h))
            });
        let reply = match answer {
            Ok(r) => ServeOut { rotors: Some(r), error: None },
            Err(e) => ServeOut { rotors: None, error: Some(format!("{e:#}")) },
        };
        writeln!(out, "{}", serde_json::to_string(&reply)?)?;
        out.flush()?;
    }
    Ok(())
}

/// `shepherd vehicle airframe`: the default airframe (PX4's X500) as an airframe file.
pub fn airframe_show() -> Result<()> {
    print!("{}", serde_yaml::to_string(&QuadrotorParams::x500())?);
    Ok(())
}
