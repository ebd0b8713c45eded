#!/usr/bin/env python3
"""Mutation check of the test suite: each entry breaks one feature (a text replacement in
one file), runs the tests that must catch it, reports CAUGHT or MISSED, and restores the
file. Run from anywhere: `python3 tests/mutants.py [NAME-SUBSTRING...]` (DDS entries need
unshare, as tests/run.sh). Not part of the test command: each entry rebuilds."""
import os, re, signal, subprocess, sys
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
M = [
 ("estimator waits for no planner report", "nodes/pipeline/src/estimator/mod.rs",
  "let status_ready = self.clock.is_first(t_ns) || self.statuses.contains(prev);", "let status_ready = true;",
  ["cargo", "test", "--release", "-p", "sim_harness", "--test", "lockstep"]),
 ("decider decides without the planner's report", "nodes/pipeline/src/decider/mod.rs",
  "            self.idle_after.get(self.clock.prev(t_ns)).copied()", "            Some(true)",
  ["cargo", "test", "--release", "-p", "sim_harness", "--test", "lockstep"]),
 ("metadata.yaml ignored", "nodes/rosbag/src/lib.rs",
  "    if let Some(meta) = metadata::read(bag)? {", "    if let Some(meta) = None::<Metadata> {",
  ["cargo", "test", "--release", "-p", "rosbag", "--test", "damage", "metadata"]),
 ("a file without its footer is complete", "nodes/rosbag/src/lib.rs",
  "    n >= MAGIC.len() * 2 + FOOTER && bytes.ends_with(MAGIC) && {", "    true || {",
  ["cargo", "test", "--release", "-p", "rosbag", "--test", "damage", "cut_after"]),
 ("recover rewrites an intact bag", "nodes/rosbag/src/lib.rs",
  "    if contents.complete && contents.damage.is_empty() && contents.warnings.is_empty() && has_metadata {", "    if false {",
  ["cargo", "test", "--release", "-p", "rosbag", "--test", "damage", "intact"]),
 ("FIFOs read", "nodes/rosbag/src/lib.rs",
  "    if meta.is_file() {", "    if meta.is_file() || std::os::unix::fs::FileTypeExt::is_fifo(&meta.file_type()) {",
  ["cargo", "test", "--release", "-p", "rosbag", "--test", "damage", "fifo"]),
 ("causes printed twice", "nodes/node_runtime/src/lib.rs",
  "        if !out.contains(&text) {", "        if true {",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "implausible"]),
 ("predictor allowed beyond the game", "nodes/cores/game_model/src/delay.rs",
  "            } else if seconds > game {", "            } else if seconds > f64::MAX {",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "implausible"]),
 ("LUT values not checked", "nodes/cores/lut_decider/src/lut.rs",
  "find(|(_, v)| !(v.is_finite() && v.abs() <= bound))", "find(|(_, v)| !v.is_finite())",
  ["cargo", "test", "--release", "-p", "lut_decider", "file_text"]),
 ("a seconds option not range-checked", "nodes/shepherd/src/cli.rs",
  "        if v.is_finite() && v >= lo && v <= hi {", "        if !v.is_nan() {",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "numeric"]),
 ("options a policy ignores accepted", "nodes/shepherd/src/sim.rs",
  "    check_policy_options(&a)?;\n", "",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "options_a_policy"]),
 ("SIGPIPE not restored", "nodes/shepherd/src/main.rs",
  "        libc::signal(libc::SIGPIPE, libc::SIG_DFL);", "        libc::signal(libc::SIGPIPE, libc::SIG_IGN);",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "closed_pipe"]),
 ("SIGINT not caught in sim", "nodes/shepherd/src/sim.rs",
  "        libc::signal(libc::SIGINT, on_sigint as *const () as libc::sighandler_t);", "",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "sigint"]),
 ("no sensor noise", "nodes/cores/sim_plant/src/sensor.rs",
  "                pos: r.pos + Vector2::new(self.pos_noise.sample(&mut self.rng), self.pos_noise.sample(&mut self.rng)),", "                pos: r.pos,",
  ["cargo", "test", "--release", "-p", "sim_plant", "noise"]),
 ("no bumpers", "nodes/cores/sim_plant/src/world.rs",
  "        if self.rules.robots.bumper_collisions {\n            self.bumpers();", "        if false {\n            self.bumpers();",
  ["cargo", "test", "--release", "-p", "sim_plant", "bumpers"]),
 ("rollout ignores obstacles", "nodes/cores/lut_decider/src/policy.rs",
  "            if self.obstacle_near(arena, contact, delay) {", "            if false && self.obstacle_near(arena, contact, delay) {",
  ["cargo", "test", "--release", "-p", "lut_decider", "obstacle"]),
 ("no robot noise", "nodes/cores/game_model/src/robot.rs",
  "    fn start_noise_burst(&mut self, rules: &GroundRobotRules) {", "    fn start_noise_burst(&mut self, rules: &GroundRobotRules) {\n        if true { return; }",
  ["cargo", "test", "--release", "-p", "game_model", "--test", "properties", "zero_mean"]),
 ("robot paths not drawn", "nodes/sim_harness/src/plot.rs",
  "            chart.draw_series(LineSeries::new(path.iter().map(|p| (p[0], p[1])), c.stroke_width(2))).map_err(to_err)?;", "",
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "plot_writes"]),
 ("parameter errors without the file", "nodes/node_runtime/src/params.rs",
  "            Some(path) => RuntimeError::InFile { path: path.to_string(), source: Box::new(e) },", "            Some(_) => e,",
  ["sh", "-c", "cargo build --release -p pipeline && cargo test --release -p shepherd --test dds bad_parameter"]),
 ("log level not checked", "nodes/node_runtime/src/args.rs",
  '        _ => Err(RuntimeError::Args(format!("--log-level: unknown severity', '        _ => Ok(log::LevelFilter::Info), #[allow(unreachable_patterns)] _ => Err(RuntimeError::Args(format!("--log-level: unknown severity',
  ["cargo", "test", "--release", "-p", "node_runtime", "errors_name_the_problem"]),
 ("no PDEATHSIG", "nodes/shepherd/src/launch/supervisor.rs",
  "                libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);", "",
  ["sh", "-c", "cargo build --release -p shepherd && cargo test --release -p shepherd --test dds killed_launcher"]),
 ("node death ignored", "nodes/shepherd/src/launch/mod.rs",
  "                failed.extend(nodes.exited());", "                let _ = nodes.exited();",
  ["sh", "-c", "cargo build --release -p shepherd && cargo test --release -p shepherd --test dds exits_non_zero"]),
 ("reproduce exits 0", "nodes/shepherd/src/eval.rs",
  "    if report.reproduce.as_ref().is_some_and(|r| !r.identical) {", "    if false {",
  ["sh", "-c", "cargo build --release -p shepherd && cargo test --release -p shepherd --test bags reproduce_fails"]),
 ("temp file beside target with fixed name", "nodes/sim_harness/src/assets.rs",
  '    let tmp = dir.join(format!(".{name}.{}.{}.tmp", std::process::id(), COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed)));',
  '    let tmp = path.with_extension("tmp"); let _ = &COUNTER; let _ = &name;',
  ["cargo", "test", "--release", "-p", "shepherd", "--test", "cli", "writes_touch"]),
 ("unknown launch argument accepted", "nodes/shepherd/src/launch/plan.rs",
  "            return Err(LaunchError::UnknownArg { path: path.to_path_buf(), name: name.clone(), declared: declared.join(\", \") });",
  "            let _ = declared;",
  ["cargo", "test", "--release", "-p", "shepherd", "--lib", "errors_name"]),

 ("held robot stalled like the permanent stall", "nodes/cores/game_model/src/robot.rs",
  "                ExitRule::StallAtEdge => RobotStatus::Stalled,", "                ExitRule::StallAtEdge | ExitRule::HoldAtEdge => RobotStatus::Stalled,",
  ["cargo", "test", "--release", "-p", "sim_harness", "--test", "closed_loop", "rules_change"]),
 ("top touch with the reversal turns clockwise", "nodes/cores/game_model/src/robot.rs",
  "            TopTouchTurn::WithReversal => rules.reversal_direction,", "            TopTouchTurn::WithReversal => -1.0,",
  ["cargo", "test", "--release", "-p", "game_model", "top_touch_directions"]),
 ("timer at t = 0 ignored", "nodes/cores/game_model/src/rules.rs",
  "        if (periods >= 1.0 || self.reversal_at_start) && tau < self.reversal_duration {", "        if periods >= 1.0 && tau < self.reversal_duration {",
  ["cargo", "test", "--release", "-p", "game_model", "timer_at_start"]),
 ("a --set rule not applied", "nodes/cores/game_model/src/rules_layers.rs",
  "            entries.push((\"--set\".to_string(), k.to_string(), v));", "            let _ = (k, v);",
  ["cargo", "test", "--release", "-p", "game_model", "file_then_sets"]),
 ("unknown rule keys accepted", "nodes/cores/game_model/src/rules_layers.rs",
  "            None => return Err(unknown()),", "            None => return Ok(()),",
  ["cargo", "test", "--release", "-p", "game_model", "errors_name_the_key"]),
 ("natural reading counts the timer's reversal too", "nodes/cores/lut_decider/src/policy.rs",
  "{ r.turn_remaining - natural } else { r.turn_remaining };", "{ r.turn_remaining } else { r.turn_remaining };",
  ["cargo", "test", "--release", "-p", "lut_decider", "a_turning_robot"]),
 ("ideal execution acts at once, not after the delay", "nodes/sim_harness/src/ideal.rs",
  "        let until = self.world.t + d.predicted_delay.max(self.dt);", "        let until = self.world.t + self.dt;",
  ["cargo", "test", "--release", "-p", "sim_harness", "--test", "closed_loop", "ideal_execution"]),
 ("independent sampling shares the draws", "nodes/cores/lut_decider/src/lut.rs",
  "                            let mut rng = stream(seed, Stream::LutElement, (state * 3 + a.index()) as u64);", "                            let mut rng = stream(seed, Stream::Lut, state as u64);",
  ["cargo", "test", "--release", "-p", "lut_decider", "independent_sampling"]),
 ("firmware reversal does not wait out a burst", "nodes/cores/game_model/src/robot.rs",
  "        if self.reversal_due && !self.noise_active && !self.top_touching() {", "        if self.reversal_due && !self.top_touching() {",
  ["cargo", "test", "--release", "-p", "game_model", "firmware_reversal_waits"]),
 ("firmware bumper ignored during a top touch", "nodes/cores/game_model/src/robot.rs",
  "            (TriggerDuringTurn::IgnoreWhileReversing, true) if !self.top_touching() => return false,\n            (TriggerDuringTurn::IgnoreWhileReversing, true) => self.turns.clear(),\n            _ => {}\n        }\n        self.turns.push(rules.reversal_duration", "            (TriggerDuringTurn::IgnoreWhileReversing, true) => return false,\n            _ => {}\n        }\n        self.turns.push(rules.reversal_duration",
  ["cargo", "test", "--release", "-p", "game_model", "firmware_bumper"]),
 ("overlapping robots not separated", "nodes/cores/sim_plant/src/world.rs",
  "        if self.rules.robots.separate_overlaps {\n            self.separate();", "        if false {\n            self.separate();",
  ["cargo", "test", "--release", "-p", "sim_plant", "overlapping"]),
 ("DQN without a target network", "nodes/sim_harness/src/dqn_train.rs",
  "            let next = target.forward(&s2)?", "            let next = net.forward(&s2)?",
  ["cargo", "test", "--release", "-p", "sim_harness", "--test", "closed_loop", "dqn_training"]),
 ("DQN weights not checked for NaN", "nodes/cores/lut_decider/src/dqn.rs",
  "                if let Some(bad) = v.iter().position(|x| !x.is_finite()) {", "                if let Some(bad) = None::<usize> {",
  ["cargo", "test", "--release", "-p", "lut_decider", "weights_round_trip"]),
 ("no /parameter_events on a set", "nodes/node_runtime/src/param_service.rs",
  "        publish_events(&events, &store).await;\n    }\n}", "    }\n}",
  ["sh", "-c", "cargo build --release -p pipeline && cargo test --release -p shepherd --test dds parameters_get_and_set"]),
 ("parameter replies echo the request's related identity", "nodes/node_runtime/src/param_service.rs",
  "    SampleIdentity { writer_guid, sequence_number }\n}", "    related.unwrap_or(SampleIdentity { writer_guid, sequence_number })\n}",
  ["sh", "-c", "cargo build --release -p pipeline && cargo test --release -p shepherd --test dds a_fast_dds_client"]),
 ("/clock subscribed reliable", "nodes/node_runtime/src/ros.rs",
  "pub const CLOCK_QOS: Qos = Qos::SensorData(1);", "pub const CLOCK_QOS: Qos = Qos::Reliable(10);",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test dds a_node_with_use_sim_time"]),
 ("sensor subscriptions reliable", "nodes/pipeline/src/topics.rs",
  "    .subscribed(Qos::SensorData(SENSOR_SUB_DEPTH))\n    .because(SENSOR);\npub const DRONE_ODOM", "    .because(SENSOR);\npub const DRONE_ODOM",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test dds estimator_names_bad_input"]),
 ("parameter services not announced", "nodes/node_runtime/src/ros.rs",
  "        self.announce_endpoints(&readers, &writers)?;\n", "        let _ = (&readers, &writers);\n",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test dds qos_per_topic_and_endpoints"]),
 ("static peers not sent to", "nodes/node_runtime/src/static_peers.rs",
  "                        let _ = tx.send_to(&buf[..n], t);\n", "                        let _ = (&tx, t);\n",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test dds ros_static_peers"]),
 ("score not latched", "nodes/pipeline/src/topics.rs",
  'TopicDef::new("sim/score", Qos::Latched,', 'TopicDef::new("sim/score", Qos::Reliable(DATA_DEPTH),',
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test dds cyclonedds_peer"]),
 ("map to NED mirrored", "nodes/cores/flight_supervisor/src/frames.rs",
  "Matrix3::new(c, s, 0.0, s, -c, 0.0, 0.0, 0.0, -1.0)", "Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, -1.0)",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test flight_stacks px4_bridge_against"]),
 ("MAVLink type mask ignores nothing", "nodes/pipeline/src/mavlink.rs",
  "    if !use_vel {\n        mask |=", "    if false {\n        mask |=",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test flight_stacks mavlink_bridge_against"]),
 ("a stale estimate is no failsafe", "nodes/cores/flight_supervisor/src/supervisor.rs",
  "        if stale(inp.estimate, p.estimate_timeout_s) {", "        if false && stale(inp.estimate, p.estimate_timeout_s) {",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test flight_stacks estimator_killed"]),
 ("PX4's offboard loss never trips", "nodes/cores/sim_plant/src/autopilot.rs",
  "            if t - last > self.params.stream_loss_s {", "            if false && t - last > self.params.stream_loss_s {",
  ["sh", "-c", "cargo build --release --workspace && cargo test --release -p shepherd --test flight_stacks setpoints_stop_reaching"]),
 ("touchdown below the floor", "nodes/cores/trajectory_planner/src/lib.rs",
  "    sp.position[2] = Some(0.0);", "    sp.position[2] = Some(-0.2);",
  ["cargo", "test", "--release", "-p", "trajectory_planner", "head_block"]),
 ("estimator yaw from z and w only", "nodes/pipeline/src/convert.rs",
  "yaw: nose.y.atan2(nose.x) })", "yaw: 2.0 * q.z.atan2(q.w) })",
  ["cargo", "test", "--release", "-p", "pipeline", "--lib", "roll_and_pitch"]),
 # Issue 17: the closed loop under the firmware's rules.
 ("odometry contacts not applied", "nodes/cores/arena_estimator/src/lib.rs",
  "                track.apply(rules, params, action, s.t, true);", "                let _ = action;",
  ["cargo", "test", "--release", "-p", "arena_estimator", "a_contact_is_taken_once"]),
 ("a report stacked on the odometry's contact", "nodes/cores/arena_estimator/src/lib.rs",
  "            if a == action && (t - ta).abs() <= params.report_window {", "            if false {",
  ["cargo", "test", "--release", "-p", "arena_estimator", "a_contact_is_taken_once"]),
 ("an observed reversal does not set the robot's clock", "nodes/cores/arena_estimator/src/lib.rs",
  "            model.set_time_in_period(rr, t, (t - start).clamp(0.0, rr.reversal_interval));", "",
  ["cargo", "test", "--release", "-p", "arena_estimator", "reversal_phase_is_inferred"]),
 ("a head block by a robot facing away", "nodes/cores/trajectory_planner/src/lib.rs",
  "        at_drone && facing && reversal && !timer && now >= t_contact - pp.head_lead", "        at_drone && reversal && !timer && now >= t_contact - pp.head_lead",
  ["cargo", "test", "--release", "-p", "trajectory_planner", "a_head_block_is_only"]),
 ("the timer's reversal taken for a head block", "nodes/cores/trajectory_planner/src/lib.rs",
  "        at_drone && facing && reversal && !timer && now >= t_contact - pp.head_lead", "        at_drone && facing && reversal && now >= t_contact - pp.head_lead",
  ["cargo", "test", "--release", "-p", "trajectory_planner", "a_head_block_is_only"]),
 ("the detour term left out of a prediction", "nodes/cores/game_model/src/delay.rs",
  "        base + self.detour_s(self.path_clearance(rules, drone, target, t, obstacles, action))", "        base",
  ["cargo", "test", "--release", "-p", "game_model", "blocked_one_longer"]),
 ("a predictor file of the older format read", "nodes/pipeline/src/decider/assets.rs",
  "        if format != PREDICTOR_FORMAT {", "        if format != PREDICTOR_FORMAT && !format.ends_with(\"-v1\") {",
  ["cargo", "test", "--release", "-p", "pipeline", "--lib", "refuses_the_older_format"]),
]
only = sys.argv[1:]
# A stopped run still restores the file it broke (the `finally` below).
signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
env = dict(os.environ, SHEPHERD_PYTHON=os.environ.get("SHEPHERD_PYTHON", f"{ROOT}/.venv/bin/python"))
missed = 0
for name, path, old, new, cmd in M:
    if only and not any(o in name for o in only):
        continue
    p = os.path.join(ROOT, path)
    src = open(p).read()
    if old not in src:
        print(f"SKIP {name}: text not found (update the entry)")
        missed += 1
        continue
    open(p, "w").write(src.replace(old, new, 1))
    try:
        r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=1200)
        out = r.stdout + r.stderr
        compiled = "error[" not in out and "could not compile" not in out
        ran = sum(int(a) + int(b) for a, b in re.findall(r"(\d+) passed; (\d+) failed", out)) > 0
        if not compiled:
            verdict = "NOT COMPILED"
        elif not ran:
            verdict = "NO TEST RAN"
        else:
            verdict = "CAUGHT" if r.returncode != 0 else "MISSED"
        missed += verdict != "CAUGHT"
        print(f"{verdict}: {name} ({' '.join(cmd)})", flush=True)
        if not compiled:
            print("\n".join(l for l in out.splitlines() if l.startswith("error"))[:500])
    finally:
        open(p, "w").write(src)
sys.exit(1 if missed else 0)
