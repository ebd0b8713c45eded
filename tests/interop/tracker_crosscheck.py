#!/usr/bin/env python3
"""Issue 20's tracker cross-check: on a camera game's recorded detections (a rosbag2 MCAP
bag of `shepherd launch launch_configs/sim_camera.yaml`), run Stone Soup's global nearest
neighbour tracker (the Hungarian method on Mahalanobis distance, Kalman filters on a
constant-velocity model, birth after repeated detections, death by covariance), and score it
and our estimator's online tracks (/arena/state) against ground truth (/sim/ground_truth)
with motmetrics: MOTA, IDF1, identity switches, position RMSE.

    tracker_crosscheck.py BAG_DIR [--threshold 0.5]

Prints one JSON object: {"ours": {...}, "stonesoup": {...}, "frames": N}. Reads the bag with
the `mcap` and `mcap-ros2-support` packages (no code of ours).
"""
import argparse
import datetime
import json
import math
import pathlib
import sys

import numpy as np
import motmetrics as mm
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
from stonesoup.deleter.error import CovarianceBasedDeleter
from stonesoup.deleter.multi import CompositeDeleter
from stonesoup.deleter.time import UpdateTimeStepsDeleter
from stonesoup.hypothesiser.distance import DistanceHypothesiser
from stonesoup.initiator.simple import MultiMeasurementInitiator
from stonesoup.measures import Mahalanobis
from stonesoup.models.measurement.linear import LinearGaussian
from stonesoup.models.transition.linear import CombinedLinearGaussianTransitionModel, ConstantVelocity
from stonesoup.predictor.kalman import KalmanPredictor
from stonesoup.types.detection import Detection
from stonesoup.types.state import GaussianState
from stonesoup.types.track import Track
from stonesoup.types.update import GaussianStateUpdate
from stonesoup.updater.kalman import KalmanUpdater

EPOCH = datetime.datetime(2026, 1, 1)
STATUS_ACTIVE = 0
KIND_TARGET = 0


def stamp_ns(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def read(bag):
    files = sorted(pathlib.Path(bag).glob("*.mcap"))
    if not files:
        sys.exit(f"{bag}: no .mcap file")
    detections, truth, states = {}, {}, {}
    for f in files:
        with open(f, "rb") as fh:
            for _, channel, _, msg in make_reader(fh, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/arena/detections", "/sim/ground_truth", "/arena/state"]):
                t = stamp_ns(msg.header)
                if channel.topic == "/arena/detections":
                    detections[t] = msg
                elif channel.topic == "/sim/ground_truth":
                    truth[t] = msg
                else:
                    states[t] = msg
    return detections, truth, states


def active(state):
    return [(r.id, r.x, r.y) for r in state.robots if r.status == STATUS_ACTIVE]


def score(frames, threshold):
    """frames: [(gt [(id, x, y)], hyp [(id, x, y)])] -> motmetrics' MOTA, IDF1, switches, RMSE."""
    acc = mm.MOTAccumulator(auto_id=True)
    for gt, hyp in frames:
        g = np.array([[x, y] for _, x, y in gt]).reshape(-1, 2)
        h = np.array([[x, y] for _, x, y in hyp]).reshape(-1, 2)
        acc.update([i for i, _, _ in gt], [i for i, _, _ in hyp], mm.distances.norm2squared_matrix(g, h, max_d2=threshold * threshold))
    s = mm.metrics.create().compute(acc, metrics=["mota", "idf1", "num_switches", "motp", "num_frames", "num_false_positives", "num_misses", "num_matches"], name="x")
    row = s.loc["x"]
    motp = float(row["motp"])
    return {
        "mota": float(row["mota"]),
        "idf1": float(row["idf1"]),
        "id_switches": int(row["num_switches"]),
        "misses": int(row["num_misses"]),
        "false_positives": int(row["num_false_positives"]),
        "matches": int(row["num_matches"]),
        "position_rmse_m": math.sqrt(motp) if not math.isnan(motp) else None,
        "frames": int(row["num_frames"]),
    }


def stonesoup_tracks(detections, frame_stamps, rules_start, q, gate2, sigma_max, miss_limit, merge):
    """Runs Stone Soup over every detection frame; returns {stamp: [(id, x, y)]} at the
    scored stamps."""
    transition = CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])
    predictor = KalmanPredictor(transition)
    base_model = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.diag([0.05**2, 0.05**2]))
    updater = KalmanUpdater(base_model)
    hypothesiser = DistanceHypothesiser(predictor, updater, measure=Mahalanobis(), missed_distance=math.sqrt(gate2))
    associator = GNNWith2DAssignment(hypothesiser)
    # Death as ours: too uncertain (position sigma beyond sigma_max), or (when miss_limit
    # is given) that many frames without an update, in view or not (Stone Soup knows no
    # footprints).
    deleter = CovarianceBasedDeleter(covar_trace_thresh=2 * sigma_max**2, mapping=[0, 2])
    if miss_limit:
        deleter = CompositeDeleter([deleter, UpdateTimeStepsDeleter(time_steps_since_update=miss_limit)], intersect=False)
    prior = GaussianState(np.array([[0.0], [0.0], [0.0], [0.0]]), np.diag([1.0, 0.5, 1.0, 0.5]))
    initiator = MultiMeasurementInitiator(prior_state=prior, measurement_model=base_model, deleter=deleter, data_associator=GNNWith2DAssignment(DistanceHypothesiser(predictor, updater, measure=Mahalanobis(), missed_distance=math.sqrt(gate2))), updater=updater, min_points=3)
    # The game's start, as the rules give it (as our estimator starts): a track per robot
    # on the start circle, driving outward.
    tracks = set()
    for (x, y, vx, vy) in rules_start:
        tracks.add(Track([GaussianStateUpdate(np.array([[x], [vx], [y], [vy]]), np.diag([0.05**2, 0.01, 0.05**2, 0.01]), hypothesis=None, timestamp=EPOCH)]))
    ids = {}
    out = {}
    wanted = set(frame_stamps)
    for t_ns in sorted(detections):
        msg = detections[t_ns]
        when = EPOCH + datetime.timedelta(microseconds=t_ns / 1000)
        dets = set()
        # The cameras' images overlap: one robot may be detected twice in a frame. Our
        # tracker takes such a second detection as the same robot; Stone Soup has no such
        # step, so detections nearer than `merge` are fused (inverse-variance) first.
        merged = []
        for d in msg.anonymous:
            if d.kind != KIND_TARGET or not (math.isfinite(d.x) and math.isfinite(d.y) and math.isfinite(d.sigma)):
                continue
            s = max(d.sigma, 1e-3)
            for m in merged:
                if math.hypot(m[0] - d.x, m[1] - d.y) < merge:
                    w1, w2 = 1 / m[2] ** 2, 1 / s**2
                    m[0], m[1], m[2] = (m[0] * w1 + d.x * w2) / (w1 + w2), (m[1] * w1 + d.y * w2) / (w1 + w2), math.sqrt(1 / (w1 + w2))
                    break
            else:
                merged.append([d.x, d.y, s])
        for x, y, s in merged:
            model = LinearGaussian(ndim_state=4, mapping=(0, 2), noise_covar=np.diag([s * s, s * s]))
            dets.add(Detection(np.array([[x], [y]]), timestamp=when, measurement_model=model))
        hyps = associator.associate(tracks, dets, when)
        used = set()
        for track, hyp in hyps.items():
            if hyp:
                track.append(updater.update(hyp))
                used.add(hyp.measurement)
            else:
                track.append(hyp.prediction)
        tracks -= deleter.delete_tracks(tracks)
        tracks |= initiator.initiate(dets - used, when)
        if t_ns in wanted:
            rows = []
            for track in tracks:
                sv = track.state_vector
                key = id(track)
                if key not in ids:
                    ids[key] = len(ids)
                rows.append((ids[key], float(sv[0, 0]), float(sv[2, 0])))
            out[t_ns] = rows
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag")
    ap.add_argument("--threshold", type=float, default=0.5)
    # Comparable settings to our tracker's defaults: the gate on the squared Mahalanobis
    # distance (13.8), death at a position sigma of 3 m, a constant-velocity process noise
    # for a 0.33 m/s robot that turns.
    ap.add_argument("--gate", type=float, default=13.8)
    ap.add_argument("--sigma-max", type=float, default=3.0)
    ap.add_argument("--q", type=float, default=0.02)
    ap.add_argument("--miss-limit", type=int, default=0, help="also delete a track after this many frames without an update (0: only by covariance)")
    ap.add_argument("--merge", type=float, default=0.3, help="fuse a frame's detections nearer than this, m (0: none)")
    ap.add_argument("--robots", type=int, default=10)
    ap.add_argument("--arena", type=float, default=20.0)
    ap.add_argument("--start-radius", type=float, default=1.0)
    ap.add_argument("--speed", type=float, default=0.33)
    a = ap.parse_args()
    detections, truth, states = read(a.bag)
    stamps = sorted(t for t in truth if t in states and t in detections)
    if not stamps:
        sys.exit(f"{a.bag}: no stamp with ground truth, detections and an arena state")
    c = a.arena / 2
    start = []
    for i in range(a.robots):
        ang = 2 * math.pi * i / a.robots
        start.append((c + a.start_radius * math.cos(ang), c + a.start_radius * math.sin(ang), a.speed * math.cos(ang), a.speed * math.sin(ang)))
    ss = stonesoup_tracks(detections, stamps, start, a.q, a.gate, a.sigma_max, a.miss_limit, a.merge)
    ours = score([(active(truth[t]), active(states[t])) for t in stamps], a.threshold)
    theirs = score([(active(truth[t]), ss.get(t, [])) for t in stamps], a.threshold)
    settings = {"gate": a.gate, "sigma_max": a.sigma_max, "q": a.q, "miss_limit": a.miss_limit, "merge": a.merge}
    print(json.dumps({"frames": len(stamps), "threshold_m": a.threshold, "ours": ours, "stonesoup": theirs, "stonesoup_settings": settings}))


if __name__ == "__main__":
    main()
