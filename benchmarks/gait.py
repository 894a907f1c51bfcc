"""``python -m benchmarks gait [--quick] [--seeds N]``: the gait goals of issue 38.

The three CMU walks of ``tests/data/cmu`` (60 frames at 30 fps from file frame 10), seen front-right
and from the side at sigma = 2 and 5 px, through ``evaluate``'s defaults (the same settings and
inputs as ``evaluate --export-openpose`` + ``reconstruct`` with the exported lengths and head:
``benchmarks/_fidelity_child.setup``); the gait analysis of ``reconstruct`` (``analyse_gait``, the
floor estimated) on the recovered joints and, by the same code, on the capture's true joints.
Per run: the mean absolute step-length error per step (steps matched by foot and end time within
0.2 s), the cadence and walking-speed errors of the means, the share of the truth's heel strikes
with one of the same foot within one frame (1/30 s), and the knee and hip flexion RMSE between the
mean cycle curves (each with its own events; sides with a cycle in both), and the same of the
ankle: the feet are the capture's heels (virtual markers) and toes (``BvhJoints.feet``), projected
with the joints, placed by ``reconstruct_feet`` from the recovered ankles with the capture's foot
lengths (as ``evaluate``'s reconstruct command gives them); the events of both analyses come
from the ankles, as ``reconstruct``'s do by default (``--events-from heels``: from the feet).
``feet_mm``: the mean distance of the recovered heels and toes from the truth's.
Writes ``benchmarks/GAIT.md`` and ``benchmarks/gait.json`` (``--quick``: one walk at
2 px, under ``benchmarks/results/``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
import warnings

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
#: Goals (2 px, 5 px): step length cm, cadence steps/min, speed %, HS share within a frame, knee, hip and
#: ankle deg.
GOALS = {2.0: (2.0, 1.0, 3.0, 0.90, 3.0, 2.5, 5.0), 5.0: (3.0, 2.0, 5.0, 0.80, 4.5, 3.5, 7.0)}
KEYS = ("step_cm", "cadence", "speed_pct", "hs_within_frame", "knee_rmse_deg", "hip_rmse_deg", "ankle_rmse_deg")


def compare(truth, rec) -> dict:
    """The errors of gait analysis ``rec`` against ``truth`` (module docstring)."""
    out = {}
    ts, rs = [s for s in truth.steps if s["included"]], [s for s in rec.steps if s["included"]]
    errs = []
    for s in ts:
        near = [r for r in rs if r["foot"] == s["foot"] and abs(r["end_s"] - s["end_s"]) < 0.2]
        if near:
            r = min(near, key=lambda r: abs(r["end_s"] - s["end_s"]))
            errs.append(abs(r["step_length_m"] - s["step_length_m"]))
    out["steps_matched"] = f"{len(errs)}/{len(ts)}"
    out["step_cm"] = 100 * float(np.mean(errs)) if errs else None
    m = lambda g, k: g.summary[k]["mean"]  # noqa: E731
    out["cadence"] = abs(m(rec, "cadence_steps_min") - m(truth, "cadence_steps_min")) if m(rec, "cadence_steps_min") else None
    out["speed_pct"] = 100 * abs(m(rec, "speed_m_s") / m(truth, "speed_m_s") - 1) if m(rec, "speed_m_s") else None
    hs_t = [(e.foot, (e.frame + truth.first) / truth.fps) for e in truth.events if e.kind == "HS"]
    hs_r = [(e.foot, (e.frame + rec.first) / rec.fps) for e in rec.events if e.kind == "HS"]
    hit = [any(f == g and abs(t - u) <= 1 / 30 + 1e-9 for g, u in hs_r) for f, t in hs_t]
    out["hs_within_frame"] = float(np.mean(hit)) if hit else None
    out["hs_error_ms"] = [round(1000 * min((abs(t - u) for g, u in hs_r if g == f), default=np.nan), 1) for f, t in hs_t]
    for joint, key in (("knee", "knee_angle"), ("hip", "hip_flexion"), ("ankle", "ankle_angle")):
        if f"{key}_r" not in truth.angles or f"{key}_r" not in rec.angles:
            out[f"{joint}_rmse_deg"] = out[f"{joint}_framewise_rmse_deg"] = None
            continue
        r = [float(np.sqrt(np.mean((truth.cycles[f"{key}_{s}"].mean(0) - rec.cycles[f"{key}_{s}"].mean(0)) ** 2)))
             for s in "rl" if len(truth.cycles[f"{key}_{s}"]) and len(rec.cycles[f"{key}_{s}"])]
        out[f"{joint}_rmse_deg"] = float(np.mean(r)) if r else None
        fr = [float(np.sqrt(np.nanmean((truth.angles[f"{key}_{s}"] - rec.angles[f"{key}_{s}"]) ** 2))) for s in "rl"]
        out[f"{joint}_framewise_rmse_deg"] = float(np.mean(fr))
    out["truth"] = {k: m(truth, k) for k in ("cadence_steps_min", "step_length_m", "speed_m_s")}
    return out


def one(walk: str, view: str, sigma: float, seed: int, heels: bool = False) -> dict:
    from gaitjax._feet.feet import reconstruct_feet
    from gaitjax._gait.analysis import analyse_gait
    from gaitjax._model.body import FOOT_POINTS
    from gaitjax._pipeline import interpret
    from gaitjax._scoring import score_feet
    from gaitjax.cli.evaluate import measured_foot_lengths

    from ._fidelity_child import setup
    t0 = time.perf_counter()
    spec = dict(walk=walk, view=view, sigma=sigma, seed=seed, missing=0.0, outliers=0.0)
    seq, obs, settings = setup(spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        interp = interpret(obs, seq.body, seq.camera, seq.head, settings)
    out = dict(spec, events_from="heels" if heels else "ankles")
    try:
        truth_feet = {k: seq.feet3d[:, i] for i, k in enumerate(FOOT_POINTS)}
        recovered = reconstruct_feet(interp.best, seq.feet2d, seq.camera, seq.body, seq.fps,
                                     lengths=measured_foot_lengths(seq), sigma_px=float(interp.pixel_sigma))
        feet = recovered.points
        out["feet_mm"] = score_feet(interp.best, recovered.stacked, seq.joints3d, seq.feet3d)["mm"]
        out.update(compare(analyse_gait(seq.joints3d, seq.fps, feet=truth_feet, feet_in_events=heels),
                           analyse_gait(interp.best, seq.fps, feet=feet, feet_in_events=heels)))
    except Exception as exc:                      # a failed analysis is a row that says why
        out["error"] = str(exc)
    out["seconds"] = time.perf_counter() - t0
    return out


def _cell(v, fmt: str, goal=None, higher=False) -> str:
    if v is None:
        return "-"
    s = format(v, fmt)
    if goal is not None and ((v < goal) if higher else (v > goal)):
        s += " ✗"
    return s


def markdown(rows: list[dict], note: str) -> str:
    head = ("| walk | view | σ px | steps | step length cm | cadence steps/min | speed % | HS within 1 frame | "
            "knee RMSE ° | hip RMSE ° | ankle RMSE ° | knee / hip / ankle frame-wise ° | feet mm |")
    lines = ["# Gait parameters against the motion capture (issue 38)", "", note, "", head,
             "|" + "---|" * 13]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['walk']} | {r['view']} | {r['sigma']:g} | {r['error']} |" + " |" * 9)
            continue
        g = GOALS[r["sigma"]]
        lines.append(f"| {r['walk']} | {r['view']} | {r['sigma']:g} | {r['steps_matched']} | "
                     f"{_cell(r['step_cm'], '.1f', g[0])} | {_cell(r['cadence'], '.2f', g[1])} | "
                     f"{_cell(r['speed_pct'], '.1f', g[2])} | {_cell(r['hs_within_frame'], '.2f', g[3], True)} | "
                     f"{_cell(r['knee_rmse_deg'], '.1f', g[4])} | {_cell(r['hip_rmse_deg'], '.1f', g[5])} | "
                     f"{_cell(r.get('ankle_rmse_deg'), '.1f', g[6])} | "
                     f"{r['knee_framewise_rmse_deg']:.1f} / {r['hip_framewise_rmse_deg']:.1f} / "
                     f"{_cell(r.get('ankle_framewise_rmse_deg'), '.1f')} | {_cell(r.get('feet_mm'), '.0f')} |")
    lines += ["", "Means over the runs, with the goals (✗ above: a run misses its goal):", "",
              "| σ px | step length cm | cadence | speed % | HS within 1 frame | knee ° | hip ° | ankle ° |",
              "|---|---|---|---|---|---|---|---|"]
    for sigma, g in GOALS.items():
        rs = [r for r in rows if r["sigma"] == sigma and "error" not in r]
        if not rs:
            continue
        mean = [np.mean([r[k] for r in rs if r.get(k) is not None]) if any(r.get(k) is not None for r in rs) else None
                for k in KEYS]
        lines.append(f"| {sigma:g} | " + " | ".join(f"{_cell(v, '.2f')} (goal {'≥' if k == 'hs_within_frame' else '≤'} {gv:g})"
                                                 for v, gv, k in zip(mean, g, KEYS)) + " |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks gait", description=__doc__)
    p.add_argument("--quick", action="store_true", help="one walk at 2 px, front-right (a minute or two)")
    p.add_argument("--seeds", type=int, default=1, help="noise seeds per walk, view and sigma")
    p.add_argument("--events-from", choices=("ankles", "heels"), default="ankles",
                   help="the events, floor and steps of both analyses from the ankles (reconstruct's default) or "
                   "the heels and toes")
    args = p.parse_args(argv)
    from ._walks import CMU
    walks, views, sigmas = (CMU[:1], ("front-right",), (2.0,)) if args.quick else (CMU, ("front-right", "side"), (2.0, 5.0))
    rows = []
    for w in walks:
        for v in views:
            for s in sigmas:
                for seed in range(args.seeds):
                    rows.append(one(w, v, s, seed, args.events_from == "heels"))
                    print(json.dumps(rows[-1]), file=sys.stderr, flush=True)
    note = (f"{len(rows)} runs: the CMU walks, 60 frames at 30 fps, camera 5 m away at 1.2 m, f = 1000 px, "
            f"{args.seeds} noise seed(s); `evaluate`'s defaults with the exported lengths and head "
            "(as `evaluate --export-openpose` + `reconstruct`); the floor estimated (no --camera-height). Steps: "
            "recovered steps matched to the truth's. ✗: the run misses the goal of its σ. The feet: the capture's "
            "toes and virtual heels, placed from the recovered ankles with the capture's foot lengths; the events, "
            f"floor and steps of both analyses from the {args.events_from}. Feet mm: the recovered heels' and toes' "
            "mean distance from the truth's.")
    out = os.path.join(HERE, "results") if args.quick else HERE
    os.makedirs(out, exist_ok=True)
    with open(os.path.join(out, "gait.json"), "w") as f:
        json.dump(rows, f, indent=1, default=float)
    with open(os.path.join(out, "GAIT.md"), "w") as f:
        f.write(markdown(rows, note))
    print(markdown(rows, note))
    return 0
