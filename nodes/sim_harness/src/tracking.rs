//! Multi-target tracking metrics of an estimate against ground truth: CLEAR MOT (MOTA,
//! MOTP as position RMSE, identity switches) and the identity measures (IDF1), as
//! `motmetrics` computes them, over the frames where both are given (issue 20, item 2).
//!
//! A frame pairs the robots in the arena (ground truth, status active) with the published
//! tracks (status active). A pair is a match when the track is within `threshold` m of
//! the robot. Per frame, a robot's match of the frame before is kept while it is still in
//! the threshold; the rest are paired by least total distance (the Hungarian method).
//! MOTA = 1 - (misses + false positives + switches) / robots, over all frames. IDF1 pairs
//! every robot with at most one track for the whole game (the pairing that is within the
//! threshold in the most frames), IDF1 = 2 IDTP / (2 IDTP + IDFP + IDFN).

use std::collections::{BTreeMap, BTreeSet};

use arena_estimator::assignment::assign;
use nalgebra::Vector2;
use serde::Serialize;
use shepherd_msgs::shepherd_msgs::msg as sm;

/// The scores over a game (or a bag).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct TrackerMetrics {
    /// Frames scored.
    pub frames: u32,
    /// Robot-frames in the arena (the MOTA denominator).
    pub ground_truth: u64,
    pub matches: u64,
    pub misses: u64,
    pub false_positives: u64,
    pub id_switches: u64,
    pub mota: f64,
    pub idf1: f64,
    /// Root mean square position error over the matches, m.
    pub position_rmse_m: f64,
    /// Distinct track ids published.
    pub tracks: u32,
    /// Threshold of a match, m.
    pub threshold_m: f64,
}

/// The scorer, fed frame by frame.
#[derive(Clone, Debug)]
pub struct TrackScorer {
    threshold: f64,
    frames: u32,
    gt: u64,
    hyp: u64,
    matches: u64,
    misses: u64,
    fps: u64,
    switches: u64,
    sq_err: f64,
    /// Each robot's track at its last match.
    last: BTreeMap<u32, u32>,
    /// Frames in which (robot, track) were within the threshold.
    together: BTreeMap<(u32, u32), u64>,
    gt_ids: BTreeSet<u32>,
    hyp_ids: BTreeSet<u32>,
}

impl TrackScorer {
    pub fn new(threshold: f64) -> TrackScorer {
        TrackScorer { threshold, frames: 0, gt: 0, hyp: 0, matches: 0, misses: 0, fps: 0, switches: 0, sq_err: 0.0, last: BTreeMap::new(), together: BTreeMap::new(), gt_ids: BTreeSet::new(), hyp_ids: BTreeSet::new() }
    }

    /// One frame: `truth` and `tracks` as (id, position). Non-finite positions are left out.
    pub fn frame(&mut self, truth: &[(u32, Vector2<f64>)], tracks: &[(u32, Vector2<f64>)]) {
        let truth: Vec<_> = truth.iter().filter(|(_, p)| p.x.is_finite() && p.y.is_finite()).collect();
        let tracks: Vec<_> = tracks.iter().filter(|(_, p)| p.x.is_finite() && p.y.is_finite()).collect();
        self.frames += 1;
        self.gt += truth.len() as u64;
        self.hyp += tracks.len() as u64;
        for (g, _) in &truth {
            self.gt_ids.insert(*g);
        }
        for (h, _) in &tracks {
            self.hyp_ids.insert(*h);
        }
        let dist = |g: usize, h: usize| (truth[g].1 - tracks[h].1).norm();
        for (gi, (g, _)) in truth.iter().enumerate() {
            for (hi, (h, _)) in tracks.iter().enumerate() {
                if dist(gi, hi) < self.threshold {
                    *self.together.entry((*g, *h)).or_default() += 1;
                }
            }
        }
        // Matches of the frame before that still hold.
        let mut pair: Vec<Option<usize>> = vec![None; truth.len()];
        let mut taken = vec![false; tracks.len()];
        for (gi, (g, _)) in truth.iter().enumerate() {
            if let Some(hi) = self.last.get(g).and_then(|h| tracks.iter().position(|(t, _)| t == h)) {
                if !taken[hi] && dist(gi, hi) < self.threshold {
                    pair[gi] = Some(hi);
                    taken[hi] = true;
                }
            }
        }
        // The rest by least total distance.
        let free_g: Vec<usize> = (0..truth.len()).filter(|&g| pair[g].is_none()).collect();
        let free_h: Vec<usize> = (0..tracks.len()).filter(|&h| !taken[h]).collect();
        if !free_g.is_empty() && !free_h.is_empty() {
            let cost: Vec<Vec<f64>> = free_g.iter().map(|&g| free_h.iter().map(|&h| if dist(g, h) < self.threshold { dist(g, h) } else { f64::INFINITY }).collect()).collect();
            if let Ok(a) = assign(&cost, 2.0 * self.threshold) {
                for (k, col) in a.into_iter().enumerate() {
                    if let Some(c) = col {
                        pair[free_g[k]] = Some(free_h[c]);
                    }
                }
            }
        }
        for (gi, (g, _)) in truth.iter().enumerate() {
            match pair[gi] {
                Some(hi) => {
                    let h = tracks[hi].0;
                    self.matches += 1;
                    self.sq_err += dist(gi, hi).powi(2);
                    if self.last.get(g).is_some_and(|prev| *prev != h) {
                        self.switches += 1;
                    }
                    self.last.insert(*g, h);
                }
                None => self.misses += 1,
            }
        }
        self.fps += (tracks.len() - pair.iter().flatten().count()) as u64;
    }

    /// One frame from the messages: the robots in the arena of `truth` against the active
    /// tracks of `estimate`.
    pub fn frame_msgs(&mut self, truth: &sm::ArenaState, estimate: &sm::ArenaState) {
        let active = |m: &sm::ArenaState| -> Vec<(u32, Vector2<f64>)> { m.robots.iter().filter(|r| r.status == sm::RobotState::STATUS_ACTIVE).map(|r| (u32::from(r.id), Vector2::new(r.x, r.y))).collect() };
        self.frame(&active(truth), &active(estimate));
    }

    pub fn finish(&self) -> TrackerMetrics {
        // IDF1: the one-to-one pairing of robots and tracks together in the most frames.
        let g: Vec<u32> = self.gt_ids.iter().copied().collect();
        let h: Vec<u32> = self.hyp_ids.iter().copied().collect();
        let most = self.together.values().copied().max().unwrap_or(0) as f64;
        let mut idtp = 0u64;
        if most > 0.0 {
            // Pair cost (most + 1) - frames together, the gate twice that bound: the least
            // total cost is the pairing with the most frames together.
            let bound = most + 1.0;
            let cost: Vec<Vec<f64>> = g.iter().map(|gi| h.iter().map(|hi| self.together.get(&(*gi, *hi)).map_or(f64::INFINITY, |&n| bound - n as f64)).collect()).collect();
            if let Ok(a) = assign(&cost, 2.0 * bound) {
                for (r, col) in a.into_iter().enumerate() {
                    if let Some(c) = col {
                        idtp += self.together.get(&(g[r], h[c])).copied().unwrap_or(0);
                    }
                }
            }
        }
        let (idfn, idfp) = (self.gt - idtp, self.hyp - idtp);
        let denom = (2 * idtp + idfp + idfn) as f64;
        TrackerMetrics {
            frames: self.frames,
            ground_truth: self.gt,
            matches: self.matches,
            misses: self.misses,
            false_positives: self.fps,
            id_switches: self.switches,
            mota: if self.gt > 0 { 1.0 - (self.misses + self.fps + self.switches) as f64 / self.gt as f64 } else { 0.0 },
            idf1: if denom > 0.0 { 2.0 * idtp as f64 / denom } else { 0.0 },
            position_rmse_m: if self.matches > 0 { (self.sq_err / self.matches as f64).sqrt() } else { 0.0 },
            tracks: h.len() as u32,
            threshold_m: self.threshold,
        }
    }
}

/// Threshold of a match for the game's scores, m: half a robot spacing at the start (the
/// robots start 0.6 m apart on a 1 m circle), well beyond the sensor's noise.
pub const MATCH_THRESHOLD_M: f64 = 0.5;

/// Pools games' metrics (sums of the counts, rates recomputed; RMSE over all matches).
pub fn pooled<'a>(games: impl Iterator<Item = &'a TrackerMetrics>) -> TrackerMetrics {
    let mut s = TrackerMetrics::default();
    let (mut sq, mut idtp2, mut idden) = (0.0, 0.0, 0.0);
    for m in games {
        s.frames += m.frames;
        s.ground_truth += m.ground_truth;
        s.matches += m.matches;
        s.misses += m.misses;
        s.false_positives += m.false_positives;
        s.id_switches += m.id_switches;
        s.tracks += m.tracks;
        s.threshold_m = m.threshold_m;
        sq += m.position_rmse_m.powi(2) * m.matches as f64;
        // IDF1 pooled as the games' IDTP over their denominators (each game's own pairing).
        let hyp = m.matches + m.false_positives;
        let den = (m.ground_truth + hyp) as f64;
        idtp2 += m.idf1 * den;
        idden += den;
    }
    if s.ground_truth > 0 {
        s.mota = 1.0 - (s.misses + s.false_positives + s.id_switches) as f64 / s.ground_truth as f64;
    }
    s.idf1 = if idden > 0.0 { idtp2 / idden } else { 0.0 };
    s.position_rmse_m = if s.matches > 0 { (sq / s.matches as f64).sqrt() } else { 0.0 };
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64) -> Vector2<f64> {
        Vector2::new(x, y)
    }

    /// A hand-counted sequence: two robots, a track that swaps to the other robot, a
    /// false track, a missed frame. The counts follow the CLEAR MOT definitions.
    #[test]
    fn counts_follow_clear_mot() {
        let mut s = TrackScorer::new(0.5);
        // Frame 1: both matched (A-1, B-2), one false track far away.
        s.frame(&[(0, v(0.0, 0.0)), (1, v(5.0, 0.0))], &[(1, v(0.1, 0.0)), (2, v(5.0, 0.1)), (9, v(10.0, 10.0))]);
        // Frame 2: robot 1 missed.
        s.frame(&[(0, v(0.0, 0.0)), (1, v(5.0, 0.0))], &[(1, v(0.0, 0.2))]);
        // Frame 3: robot 0 is now covered by track 3 (track 1 is gone): a switch.
        s.frame(&[(0, v(0.0, 0.0)), (1, v(5.0, 0.0))], &[(3, v(0.0, 0.0)), (2, v(5.0, 0.0))]);
        let m = s.finish();
        assert_eq!((m.ground_truth, m.matches, m.misses, m.false_positives, m.id_switches), (6, 5, 1, 1, 1));
        assert!((m.mota - (1.0 - 3.0 / 6.0)).abs() < 1e-12, "{m:?}");
        // IDF1: 0-1 together twice, 1-2 twice, 0-3 once: the pairing 0-1, 1-2 gives IDTP 4,
        // IDFN 6 - 4, IDFP 6 - 4 (six track-frames).
        assert!((m.idf1 - 8.0 / 12.0).abs() < 1e-12, "{m:?}");
        let rmse = ((0.01 + 0.01 + 0.04 + 0.0 + 0.0) / 5.0f64).sqrt();
        assert!((m.position_rmse_m - rmse).abs() < 1e-12, "{m:?}");
        assert_eq!(m.tracks, 4);
    }

    /// A match of the frame before is kept while in the threshold, even when another track
    /// is nearer now (no switch is counted for a crossing the tracker got right).
    #[test]
    fn a_held_match_is_kept() {
        let mut s = TrackScorer::new(0.5);
        s.frame(&[(0, v(0.0, 0.0))], &[(7, v(0.0, 0.0))]);
        s.frame(&[(0, v(0.0, 0.0))], &[(7, v(0.4, 0.0)), (8, v(0.05, 0.0))]);
        let m = s.finish();
        assert_eq!((m.matches, m.id_switches, m.false_positives), (2, 0, 1));
    }
}
