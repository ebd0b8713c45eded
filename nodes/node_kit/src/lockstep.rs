//! Lockstep bookkeeping shared by the steppers: every message carries the stamp of the
//! control step it belongs to, a node processes step k once every input of step k is in
//! (so the result does not depend on arrival order), and a re-sent step is answered again.

/// Messages of one topic keyed by their stamp (ns). Duplicates (the plant re-sends a step
/// until it is answered) replace each other. Lockstep keeps only a few entries in flight,
/// so they live in a sorted vector that allocates nothing once warm.
pub struct StepBuffer<T> {
    items: Vec<(i64, T)>,
}

impl<T> Default for StepBuffer<T> {
    fn default() -> Self {
        StepBuffer { items: Vec::new() }
    }
}

impl<T> StepBuffer<T> {
    fn find(&self, stamp: i64) -> Result<usize, usize> {
        self.items.binary_search_by_key(&stamp, |(k, _)| *k)
    }
    pub fn insert(&mut self, stamp: i64, v: T) {
        match self.find(stamp) {
            Ok(i) => self.items[i].1 = v,
            Err(i) => self.items.insert(i, (stamp, v)),
        }
    }
    pub fn get(&self, stamp: i64) -> Option<&T> {
        self.find(stamp).ok().map(|i| &self.items[i].1)
    }
    pub fn contains(&self, stamp: i64) -> bool {
        self.find(stamp).is_ok()
    }
    pub fn take(&mut self, stamp: i64) -> Option<T> {
        self.find(stamp).ok().map(|i| self.items.remove(i).1)
    }
    /// Drops everything at or before `stamp`.
    pub fn drop_through(&mut self, stamp: i64) {
        let n = self.items.partition_point(|(k, _)| *k <= stamp);
        self.items.drain(..n);
    }
    /// The earliest stamp after `stamp`.
    pub fn first_after(&self, stamp: i64) -> Option<i64> {
        let i = self.items.partition_point(|(k, _)| *k <= stamp);
        self.items.get(i).map(|(k, _)| *k)
    }
    pub fn len(&self) -> usize {
        self.items.len()
    }
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }
}

/// How a step's driving sample (the one that carries the step: the estimator's odometry,
/// the decider's and the planner's arena state) stands against what the join has run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrival {
    /// A step not run yet, seen for the first time.
    New,
    /// A step not run yet, seen again (re-sent while it waits): the newer sample replaces it.
    Again,
    /// The last step run, re-sent: something downstream may have lost its answer.
    Answered,
    /// A step before the last one run: nothing to do.
    Stale,
}

/// The lockstep join every stepper runs: a step's driving sample is buffered by its stamp
/// until the stepper says that step's other inputs are in (`next_ready`), steps run in stamp
/// order and each once (a later step waits for an earlier one), and a re-sent sample is
/// classified so the stepper can answer it again. The other inputs live in the stepper's own
/// [`StepBuffer`]s: which of them a step needs (a frame on sensor steps, the planner's report
/// of the step before, a decision when the planner is idle) is the stepper's rule, given to
/// `next_ready` as a predicate.
pub struct StepJoin<D> {
    pending: StepBuffer<D>,
    /// The last step run (ns), -1 before the first.
    done: i64,
}

impl<D> Default for StepJoin<D> {
    fn default() -> Self {
        StepJoin { pending: StepBuffer::default(), done: -1 }
    }
}

impl<D> StepJoin<D> {
    /// How the driving sample of step `t_ns` stands, without taking it.
    pub fn classify(&self, t_ns: i64) -> Arrival {
        if t_ns > self.done {
            if self.pending.contains(t_ns) {
                Arrival::Again
            } else {
                Arrival::New
            }
        } else if t_ns == self.done {
            Arrival::Answered
        } else {
            Arrival::Stale
        }
    }

    /// Buffers the driving sample of step `t_ns` if that step has not run, and says how it
    /// stood.
    pub fn offer(&mut self, t_ns: i64, d: D) -> Arrival {
        let a = self.classify(t_ns);
        if matches!(a, Arrival::New | Arrival::Again) {
            self.pending.insert(t_ns, d);
        }
        a
    }

    /// The earliest waiting step, taken out and marked run, if `ready` says its other inputs
    /// are in; None if nothing waits or the earliest is not ready (the later ones wait for it).
    pub fn next_ready(&mut self, ready: impl FnOnce(i64) -> bool) -> Option<(i64, D)> {
        let t_ns = self.pending.first_after(self.done)?;
        if !ready(t_ns) {
            return None;
        }
        let d = self.pending.take(t_ns).expect("first_after returned a present stamp");
        self.run(t_ns);
        Some((t_ns, d))
    }

    /// Marks step `t_ns` run without buffering its sample (the stepper ran it as it came:
    /// nothing earlier was waiting and its inputs were in). Only for a step after the last run.
    pub fn run_unbuffered(&mut self, t_ns: i64) {
        debug_assert!(t_ns > self.done && self.pending.first_after(self.done).is_none_or(|k| k >= t_ns));
        self.run(t_ns);
    }

    /// Whether the sample of step `t_ns` is in (the plant's side: the step it is on).
    pub fn has(&self, t_ns: i64) -> bool {
        self.pending.contains(t_ns)
    }

    /// Runs step `t_ns` now, with its sample if it came (the plant's side: the plant owns
    /// the step clock and steps on with the last setpoint when one never comes).
    pub fn take_step(&mut self, t_ns: i64) -> Option<D> {
        let d = self.pending.take(t_ns);
        self.run(t_ns);
        d
    }

    fn run(&mut self, t_ns: i64) {
        self.done = t_ns;
        self.pending.drop_through(t_ns);
    }

    /// The last step run (ns), -1 before the first.
    pub fn done(&self) -> i64 {
        self.done
    }

    /// Whether no step waits.
    pub fn is_idle(&self) -> bool {
        self.pending.is_empty()
    }
}

/// Where the control steps of a game fall: step k is stamped `start_ns + k * dt_ns`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct StepClock {
    pub dt_ns: i64,
    /// Stamp of the first step (0 for a game; a delay-fit flight starts mid-game).
    pub start_ns: i64,
}

impl StepClock {
    pub fn new(control_rate_hz: f64) -> StepClock {
        StepClock { dt_ns: game_model::time::to_nanos(1.0 / control_rate_hz), start_ns: 0 }
    }

    pub fn starting_at(self, start_ns: i64) -> StepClock {
        StepClock { start_ns, ..self }
    }

    /// The index of the step stamped `t_ns`.
    pub fn index(&self, t_ns: i64) -> u64 {
        ((t_ns - self.start_ns).max(0) / self.dt_ns) as u64
    }

    /// Whether `t_ns` is the first step (which has no step before it to wait for).
    pub fn is_first(&self, t_ns: i64) -> bool {
        t_ns <= self.start_ns
    }

    /// The stamp of the step before the one stamped `t_ns`.
    pub fn prev(&self, t_ns: i64) -> i64 {
        t_ns - self.dt_ns
    }
}

/// The fastest control or sensor rate a node takes, Hz: a 600 s game at it is 600,000 steps.
pub const MAX_RATE_HZ: f64 = 1000.0;

node_runtime::node_parameters! {
    /// The control clock's rate, declared once for the whole set: the plant steps by it
    /// and the sensor, estimator, decider and planner count its steps (a node that
    /// counted otherwise would wait for steps that never come). Shared parameter struct.
    pub struct ControlRate {
        /// Control steps per second: the plant's step clock, which every node of the set counts by (launch_configs/params/common.yaml sets it once for all).
        pub control_rate_hz: f64 = 50.0,
    }
}

impl node_runtime::NodeParameters for ControlRate {}

impl ControlRate {
    /// The step clock of a game starting at 0.
    pub fn clock(&self) -> StepClock {
        StepClock::new(self.control_rate_hz)
    }

    /// Seconds per step.
    pub fn dt(&self) -> f64 {
        1.0 / self.control_rate_hz
    }

    /// The range check every node taking it applies.
    pub fn check(&self) -> Result<(), String> {
        node_runtime::params::in_ranges(&[("control_rate_hz", self.control_rate_hz, 1.0, MAX_RATE_HZ)])
    }
}

node_runtime::node_parameters! {
    /// The sensor clock's rate, declared once: the sensor makes a frame on every
    /// `round(control_rate_hz / sensor_rate_hz)`-th step, the estimator waits for a frame on
    /// those steps and the plant measures detection-to-setpoint latency on them.
    pub struct SensorRate {
        /// Sensor frames per second: a frame every round(control_rate_hz / sensor_rate_hz) control steps, counted from the first.
        pub sensor_rate_hz: f64 = 10.0,
    }
}

impl node_runtime::NodeParameters for SensorRate {}

impl SensorRate {
    /// Control steps between frames.
    pub fn period_steps(&self, control: &ControlRate) -> u64 {
        game_model::time::sensor_period_steps(control.control_rate_hz, self.sensor_rate_hz)
    }

    /// The range check (at most one frame per control step).
    pub fn check(&self, control: &ControlRate) -> Result<(), String> {
        node_runtime::params::in_ranges(&[("sensor_rate_hz", self.sensor_rate_hz, 0.01, control.control_rate_hz)])
    }
}

/// A rejected input: (topic, what was wrong).
pub type BadInput = (&'static str, String);

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_buffer_keeps_one_entry_per_stamp_in_order() {
        let mut b = StepBuffer::default();
        for (k, v) in [(40, 'd'), (20, 'b'), (30, 'c'), (20, 'B'), (10, 'a')] {
            b.insert(k, v);
        }
        assert_eq!(b.len(), 4, "a re-sent stamp replaces its entry");
        assert_eq!(b.get(20), Some(&'B'));
        assert_eq!(b.first_after(10), Some(20));
        assert_eq!(b.first_after(25), Some(30));
        assert_eq!(b.first_after(40), None);
        assert_eq!(b.take(30), Some('c'));
        assert!(!b.contains(30));
        b.drop_through(20);
        assert_eq!((b.len(), b.first_after(-1)), (1, Some(40)));
        b.drop_through(100);
        assert!(b.is_empty());
    }

    /// Runs every ready step of `j` (ready: its stamp is in `inputs`), returning what ran.
    fn drain(j: &mut StepJoin<char>, inputs: &[i64]) -> Vec<(i64, char)> {
        std::iter::from_fn(|| j.next_ready(|t| inputs.contains(&t))).collect()
    }

    #[test]
    fn the_join_runs_steps_in_stamp_order_whatever_the_arrival_order() {
        let mut j = StepJoin::default();
        for (t, c) in [(30, 'c'), (10, 'a'), (20, 'b')] {
            assert_eq!(j.offer(t, c), Arrival::New);
        }
        assert_eq!(drain(&mut j, &[10, 20, 30]), vec![(10, 'a'), (20, 'b'), (30, 'c')]);
        assert!(j.is_idle());
        assert_eq!(j.done(), 30);
    }

    #[test]
    fn a_step_waits_for_its_inputs_and_the_later_steps_wait_for_it() {
        let mut j = StepJoin::default();
        j.offer(10, 'a');
        j.offer(20, 'b');
        assert_eq!(drain(&mut j, &[20]), vec![], "step 20 is ready but step 10 is not: nothing runs");
        assert_eq!(j.done(), -1);
        assert_eq!(drain(&mut j, &[10, 20]), vec![(10, 'a'), (20, 'b')]);
    }

    #[test]
    fn a_duplicate_of_a_waiting_step_replaces_it_and_runs_once() {
        let mut j = StepJoin::default();
        assert_eq!(j.offer(10, 'a'), Arrival::New);
        assert_eq!(j.offer(10, 'A'), Arrival::Again);
        assert_eq!(drain(&mut j, &[10]), vec![(10, 'A')]);
        assert_eq!(drain(&mut j, &[10]), vec![]);
    }

    #[test]
    fn a_re_sent_step_after_it_ran_is_answered_or_stale_and_never_runs_again() {
        let mut j = StepJoin::default();
        j.offer(10, 'a');
        j.offer(20, 'b');
        drain(&mut j, &[10, 20]);
        assert_eq!(j.offer(20, 'x'), Arrival::Answered, "the last step run, re-sent");
        assert_eq!(j.offer(10, 'y'), Arrival::Stale);
        assert!(j.is_idle(), "neither is buffered");
        assert_eq!(drain(&mut j, &[10, 20]), vec![]);
    }

    #[test]
    fn a_missing_step_is_skipped_once_a_later_one_is_complete() {
        // Lockstep steps are never lost for good (the plant re-sends until answered), but
        // a stepper that never gets step 20's sample must not stall on step 30.
        let mut j = StepJoin::default();
        j.offer(10, 'a');
        j.offer(30, 'c');
        assert_eq!(drain(&mut j, &[10, 30]), vec![(10, 'a'), (30, 'c')]);
        assert_eq!(j.offer(20, 'b'), Arrival::Stale, "arriving after step 30 ran");
    }

    #[test]
    fn a_late_joiner_starts_at_the_first_step_it_sees() {
        let mut j = StepJoin::default();
        assert_eq!(j.offer(5_000, 'k'), Arrival::New);
        assert_eq!(drain(&mut j, &[5_000]), vec![(5_000, 'k')]);
        assert_eq!(j.offer(5_020, 'l'), Arrival::New);
        assert_eq!(drain(&mut j, &[5_020]), vec![(5_020, 'l')]);
    }

    #[test]
    fn a_step_run_as_it_came_counts_as_run() {
        let mut j: StepJoin<char> = StepJoin::default();
        j.run_unbuffered(10);
        assert_eq!((j.done(), j.classify(10), j.classify(20)), (10, Arrival::Answered, Arrival::New));
    }

    #[test]
    fn the_plant_side_steps_on_with_or_without_its_sample() {
        let mut j = StepJoin::default();
        j.offer(20, 'b');
        assert!(!j.has(0) && j.has(20));
        assert_eq!(j.take_step(0), None, "step 0's setpoint never came");
        assert_eq!(j.take_step(20), Some('b'));
        assert_eq!(j.offer(20, 'x'), Arrival::Answered, "a setpoint for a step flown is not kept");
        assert!(!j.has(20));
    }

    #[test]
    fn steps_are_counted_from_the_first() {
        let c = StepClock::new(50.0).starting_at(1_000_000_000);
        assert_eq!(c.dt_ns, 20_000_000);
        assert_eq!(c.index(1_000_000_000), 0);
        assert_eq!(c.index(1_100_000_000), 5);
        assert!(c.is_first(1_000_000_000) && !c.is_first(1_020_000_000));
        assert_eq!(c.prev(1_020_000_000), 1_000_000_000);
    }
}
