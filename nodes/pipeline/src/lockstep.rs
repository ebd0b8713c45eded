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
