"""``python -m benchmarks real_trial --data DIR [--cameras camNN ...] [--runs segments height ...] [--cache]
[--out DIR]``: ``gaitjax reconstruct`` on a real detector's output, each of four calibrated cameras scored against
the other three.

The data is Pose2Sim's demo "BalancingTrial" (``/work/shared/data/pose2sim-balancing``, its
README): OpenPose BODY_25B per camera (``pose-associated/camNN_json``), the calibration
(``Calib_qualisys.toml``) and Pose2Sim's triangulation of all four cameras (``pose-3d/*.trc``,
unfiltered).  It is a real person balancing and stepping, not cyclic walking, 100 frames at 60 Hz.

Per camera, ``gaitjax reconstruct`` runs with its defaults and the inputs only (``--format body25b
--camera Calib_qualisys.toml --camera-name camNN --fps 60``: the calibration's extrinsics give
the floor), twice: ``segments``, the TRC joints' median segment lengths (``--segments``); and
``height``, the subject's height from the TRC (the head-top marker's height above the floor,
95th percentile over frames) only (``--height``).  ``segments-fit`` and ``height-fit`` add
``--fit-lengths`` (the lengths fitted to the detector's points, the given ones a prior); every row
says how far the lengths it was held to lie from the TRC's (``lengths_vs_trc_mm``).  Each result is
scored (``gaitjax score``) in the camera's frame against two references: ``others``, the DLT
triangulation of the other three cameras' detections (``--reference-cameras``; independent of the
camera scored), and ``trc``,
Pose2Sim's TRC (which includes that camera's own detections).  ``reference gap`` is the MPJPE of
the ``others`` reference against the TRC, the disagreement of the two references.  The noise
column holds ``reconstruct``'s pixel-noise estimate against the camera's detections' error
(``detection_error_px``: against the others' triangulation projected into it, the calibration's
shift taken out).  A refused run
records its one-line message as its status.

Writes ``benchmarks/REAL_TRIAL.md`` and ``benchmarks/real_trial.json`` (``--out``: elsewhere); Ctrl-C
writes the runs that finished, and says so.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import io
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CAMERAS = ("cam01", "cam02", "cam03", "cam04")
RUNS = ("segments", "height")
#: Every run ``--runs`` may name: the default two, and the same with ``--fit-lengths``.
ALL_RUNS = RUNS + ("segments-fit", "height-fit")
TRC = "pose-3d/S00_P00_T01_BalancingTrial_0-100.trc"
CALIB = "Calib_qualisys.toml"
FPS = 60
#: The normal distribution's sd over its median absolute deviation.
ROBUST = 1.4826


def reference_inputs(data: str) -> tuple[dict, float]:
    """The TRC joints' median segment lengths (m) and the subject's height (m)."""
    from gaitjax._data.trc import read_trc, to_world, trc_joints
    from gaitjax._model.body import SEGMENT_NAMES, SEGMENTS

    trc = read_trc(os.path.join(data, TRC))
    world = to_world(trc_joints(trc))
    lengths = {n: float(np.nanmedian(np.linalg.norm(world[:, b] - world[:, a], axis=-1)))
               for n, (a, b) in zip(SEGMENT_NAMES, SEGMENTS)}
    head = to_world(trc.marker("Head"))[:, 2]                     # world z up, floor z = 0
    return lengths, float(np.nanpercentile(head, 95))


def reconstruct(argv: list[str], timeout: float, cache: bool = False) -> tuple[dict | None, str, float]:
    """``gaitjax reconstruct ARGV --json --quiet`` in a fresh process (compilation included, unless
    ``cache``: then the persistent compilation cache is used):
    ``(result or None, status, wall s)``; the status is "ok" or the error's last line."""
    env = dict(os.environ)
    env.pop("GAITJAX_NO_CACHE", None)
    if not cache:
        env["GAITJAX_NO_CACHE"] = "1"
    t0 = time.perf_counter()
    try:
        proc = subprocess.run([sys.executable, "-m", "gaitjax.cli", "reconstruct", *argv, "--json", "--quiet"],
                              capture_output=True, text=True, timeout=timeout, env=env, cwd=ROOT)
    except subprocess.TimeoutExpired:
        return None, f"timed out after {timeout:.0f} s", time.perf_counter() - t0
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        line = (proc.stderr.strip().splitlines() or [f"exit {proc.returncode}"])[-1]
        return None, line.removeprefix("gaitjax reconstruct: error: "), wall
    return json.loads(proc.stdout.strip().splitlines()[-1]), "ok", wall


def score(result_dir: str, data: str, camera: str, reference: list[str], out: str) -> dict:
    """``gaitjax score`` in this process: its JSON."""
    from gaitjax.cli import main

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        status = main(["score", result_dir, "--camera", os.path.join(data, CALIB), "--camera-name", camera,
                       *reference, "--out", out, "--json", "--quiet"])
    if status != 0:
        return {"error": (err.getvalue().strip().splitlines() or ["failed"])[-1]}
    return json.loads(buf.getvalue())


def references(data: str, camera: str) -> dict[str, list[str]]:
    others = [os.path.join(data, "pose-associated", f"{c}_json") for c in CAMERAS if c != camera]
    return {"others": ["--reference-cameras", *others], "trc": ["--reference", os.path.join(data, TRC)]}


@functools.lru_cache(maxsize=None)
def _others_triangulated(data: str, camera: str):
    """``(camera's calibration, the other three cameras' triangulation [frames, 14, 3], world m)``."""
    from gaitjax._data.calibration import read_calibration, select_camera
    from gaitjax._data.triangulate import keypoint_joints, triangulate_folders

    cams = read_calibration(os.path.join(data, CALIB))
    others = [c for c in CAMERAS if c != camera]
    tri = keypoint_joints(triangulate_folders([os.path.join(data, "pose-associated", f"{c}_json") for c in others],
                                              [select_camera(cams, c) for c in others]))
    return select_camera(cams, camera), tri


def reference_gap(data: str, camera: str) -> float:
    """MPJPE (mm) of the other cameras' triangulation against the TRC, in the camera's frame."""
    from gaitjax._data.trc import read_trc, to_world, trc_joints
    from gaitjax._scoring import score as score_arrays

    cam, tri = _others_triangulated(data, camera)
    trc = to_world(trc_joints(read_trc(os.path.join(data, TRC))))
    return score_arrays(cam.to_camera(tri), cam.to_camera(trc))["mpjpe_mm"]


def detection_error_px(data: str, camera: str) -> dict:
    """The camera's detections against the other three cameras' triangulation projected into it
    (with its lens), over the 14 joints (a pair: its midpoint) wherever both exist: the median
    shift ``offset_px [2]`` (the calibration's: cam01 and cam03 sit about 30 px off), the RMS per
    axis with it (``rms_per_axis_px``) and without it (``rms_per_axis_unshifted_px``), and the
    points counted.  The triangulation's own error counts in it, so it bounds the detector's error
    from above; ``pixel_sigma_px`` (the noise ``reconstruct`` estimated and weighted the
    refinement with) is held against the unshifted RMS."""
    from gaitjax._data.triangulate import _walker, keypoint_joints

    cam, tri = _others_triangulated(data, camera)
    kp = _walker(os.path.join(data, "pose-associated", f"{camera}_json"), "body25b", 0.1)
    seen = np.where(kp[..., 2:] >= 0.1, kp[..., :2], np.nan)
    uv = keypoint_joints(np.concatenate([seen, np.zeros_like(seen[..., :1])], -1))[..., :2]
    d = cam.project(tri) - uv                                            # [frames, 14, 2]
    ok = np.isfinite(d).all(-1)
    offset = np.median(d[ok], 0)
    r = d[ok] - offset
    return {"offset_px": offset.tolist(), "rms_per_axis_px": float(np.sqrt(np.mean(d[ok] ** 2))),
            "rms_per_axis_unshifted_px": float(np.sqrt(np.mean(r ** 2))),
            "robust_sd_per_axis_px": float(ROBUST * np.median(np.abs(r - np.median(r, 0)))),
            "points": int(ok.sum())}


def reference_factors(path: str = os.path.join(HERE, "detector_error.json")) -> dict:
    """Per camera, ``benchmarks/detector_error.json``'s ``reference_factor``: by simulation, how much
    the other three cameras' triangulation error inflates the measured spread of the camera's
    detections (``{}`` where that file is missing)."""
    if not os.path.exists(path):
        return {}
    with open(path) as f:
        d = json.load(f)
    return {c["camera"]: {"factor": c["reference_factor"], "commit": d.get("commit")} for c in d["cameras"]}


def one(data: str, camera: str, run: str, segments: str, height: float, tmp: str, timeout: float,
        cache: bool = False, lengths: dict | None = None) -> dict:
    out = os.path.join(tmp, f"{camera}_{run}")
    body = ["--segments", segments] if run.startswith("segments") else ["--height", f"{height:.4f}"]
    body += ["--fit-lengths"] if run.endswith("-fit") else []
    argv = [os.path.join(data, "pose-associated", f"{camera}_json"), "--format", "body25b", "--camera",
            os.path.join(data, CALIB), "--camera-name", camera, "--fps", str(FPS), *body, "--out", out]
    result, status, wall = reconstruct(argv, timeout, cache)
    row = {"camera": camera, "run": run, "status": status, "wall_s": round(wall, 1),
           "command": "gaitjax reconstruct " + " ".join(argv)}
    if result is None:
        return row
    row["frames"] = result["frames"]
    row["refined"] = result["refined"]
    row["floor"] = result.get("floor")
    row["segment_lengths_m"] = result["segment_lengths_m"]
    row["pixel_sigma_px"] = result.get("pixel_sigma_px")
    fitted = (result.get("refine") or {}).get("lengths")
    if fitted is not None:
        row["fitted_lengths"] = fitted
    if lengths is not None:
        row["lengths_vs_trc_mm"] = _lengths_vs(fitted, result["segment_lengths_m"], lengths)
    for name, ref in references(data, camera).items():
        s = score(out, data, camera, ref, os.path.join(out, f"score_{name}"))
        row[name] = s if "error" in s else {k: s[k] for k in (
            "mpjpe_mm", "rootrel_mpjpe_mm", "pa_mpjpe_mm", "root_error_mm", "gross_error_rate", "root_offset_mm",
            "frames", "per_joint_mm", "feet") if k in s}
    if result.get("feet"):
        row["feet"] = result["feet"]
    return row


def _lengths_vs(fitted: dict | None, given: dict, trc: dict) -> dict:
    """RMS and largest difference (mm) of the lengths the answer was held to (the fitted ones
    where ``--fit-lengths`` ran, else the given or estimated ones) from the TRC's."""
    used = dict(given)
    if fitted is not None:
        used.update({k: v for k, v in (fitted.get("fitted_lengths_m") or {}).items() if k in used})
    d = np.array([1000.0 * (used[k] - trc[k]) for k in trc if k in used])
    return {"rms_mm": float(np.sqrt(np.mean(d * d))), "max_abs_mm": float(np.abs(d).max())}


def _cell(row: dict, ref: str) -> str:
    s = row.get(ref)
    if s is None:
        return "-"
    if "error" in s:
        return s["error"]
    return f"{s['mpjpe_mm']:.0f} / {s['rootrel_mpjpe_mm']:.0f} / {s['pa_mpjpe_mm']:.0f}"


def table(rows: list[dict], meta: dict) -> str:
    again = f"; the detections' error measured again at {meta['detection_error_at']}" \
        if "detection_error_at" in meta else ""
    lines = [f"## A real trial: four calibrated cameras, each scored against the others (at {meta['commit']}{again})",
             "",
             "Pose2Sim's demo BalancingTrial (OpenPose BODY_25B, 100 frames at 60 Hz, a person balancing on one "
             "leg and stepping, not walking). `gaitjax reconstruct` with its defaults and the inputs only "
             "(`--format body25b --camera Calib_qualisys.toml --camera-name camNN --fps 60`, the floor from the "
             f"extrinsics), given the TRC's median segment lengths (`segments`) or the height {meta['height_m']:.3f} m "
             "estimated from it (`height`). MPJPE in mm, absolute / root-relative / PA, in the camera's frame, "
             "against the other three cameras triangulated (`others`, independent of the camera) and against "
             "Pose2Sim's TRC (which includes the camera's own detections). `reference gap`: the `others` "
             "reference's MPJPE against the TRC. cam01 and cam03 sit about 30 px off the other cameras (a "
             "principal point error): their absolute errors are the calibration's as much as the method's. "
             "The noise columns hold `reconstruct`'s pixel-noise estimate against the camera's detections' error "
             "per axis, measured against the others' triangulation projected into it (the calibration's shift "
             "taken out): its RMS; the RMS over the camera's reference factor (`benchmarks/DETECTOR_ERROR.md`: "
             "by simulation, how much the triangulation's own error inflates the spread, so the detector's "
             "own RMS is about this); and its robust sd (1.4826 MAD), which leaves out the tails (swapped and "
             "lost points) that dominate the RMS. Wall "
             f"time: one process per run, compilation included, on {meta['cpus']} CPUs shared with other jobs "
             f"(load average {meta['load_start']:.1f} at the start, {meta['load_end']:.1f} at the end).", "",
             "| camera | lengths | status | frames scored | others: abs / root-rel / PA | TRC: abs / root-rel / PA "
             "| reference gap | noise estimate px | the detections' error px per axis: RMS (estimate / it) "
             "| RMS over the reference factor (estimate / it) | robust sd (estimate / it) | wall s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        scored = r["others"]["frames"]["scored"] if isinstance(r.get("others"), dict) and "frames" in r["others"] \
            else "-"
        gap = meta["reference_gap_mm"].get(r["camera"])
        det, est = meta.get("detection_error", {}).get(r["camera"]), r.get("pixel_sigma_px")
        factor = (meta.get("reference_factor", {}).get(r["camera"]) or {}).get("factor")
        errors = [] if det is None else [det["rms_per_axis_unshifted_px"],
                                         None if factor is None else det["rms_per_axis_unshifted_px"] / factor,
                                         det.get("robust_sd_per_axis_px")]
        noise = " | ".join("-" if e is None or est is None else f"{e:.1f} ({est / e:.2f})" for e in errors) \
            if errors else "- | - | -"
        lines.append(f"| {r['camera']} | {r['run']} | {r['status']} | {scored} | {_cell(r, 'others')} | "
                     f"{_cell(r, 'trc')} | {'-' if gap is None else f'{gap:.0f}'} | "
                     f"{'-' if est is None else f'{est:.2f}'} | {noise} | {r['wall_s']:.0f} |")
    feet = [r for r in rows if any(isinstance(r.get(k), dict) and "feet" in r[k] for k in ("others", "trc"))]
    if feet:
        lines += ["", "The feet (BODY_25B's heels and big toes, placed from the reconstructed ankles; "
                  "`gaitjax score`'s `feet`): the heels' and toes' mean distance from the reference's (absolute, and each from its own "
                  "ankle, mm), and each foot's ankle angle RMSE (°), the reconstruction's shank and foot against the "
                  "reference's; the foot lengths `reconstruct` estimated (ankle-heel, ankle-toe, heel-toe, m).", "",
                  "| camera | lengths | others: feet mm / from ankle / ankle R / L ° | TRC: feet mm / from ankle / "
                  "ankle R / L ° | foot lengths m |", "|---|---|---|---|---|"]
        for r in feet:
            cells = []
            for k in ("others", "trc"):
                f = (r.get(k) or {}).get("feet")
                if not f:
                    cells.append("-")
                    continue
                rel = [v["from_ankle_mm"] for v in f["points"].values() if v["from_ankle_mm"] is not None]
                a = f["ankle_rmse_deg"]
                fmt = lambda v: "-" if v is None else f"{v:.0f}"  # noqa: E731
                cells.append(f"{fmt(f['mm'])} / {fmt(np.mean(rel) if rel else None)} / {fmt(a['r'])} / {fmt(a['l'])}")
            fl = (r.get("feet") or {}).get("lengths_m") or {}
            lens = " / ".join(f"{fl[k]:.3f}" for k in ("ankle_heel", "ankle_toe", "heel_toe") if k in fl) or "-"
            lines.append(f"| {r['camera']} | {r['run']} | {cells[0]} | {cells[1]} | {lens} |")
    if "interrupted_after_runs" in meta:
        lines += ["", f"Interrupted: only the {meta['interrupted_after_runs']} run(s) above finished."]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m benchmarks real_trial", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--data", required=True, help="the pose2sim-balancing folder (its README)")
    p.add_argument("--cameras", nargs="+", default=list(CAMERAS), choices=CAMERAS)
    p.add_argument("--runs", nargs="+", default=list(RUNS), choices=ALL_RUNS,
                   help="which lengths: the TRC's (segments), the height's (height), each also with "
                        "--fit-lengths (segments-fit, height-fit)")
    p.add_argument("--cache", action="store_true",
                   help="use the persistent compilation cache (the wall times then leave out compiling)")
    p.add_argument("--timeout", type=float, default=3600.0, help="seconds per reconstruct run")
    p.add_argument("--out", default=HERE, help="folder of REAL_TRIAL.md and real_trial.json")
    p.add_argument("--from-json", metavar="FILE",
                   help="run nothing: keep FILE's runs, measure the detections' error again (--data; it needs "
                        "no reconstruct) and rewrite the table")
    args = p.parse_args(argv)
    os.environ.setdefault("GAITJAX_NO_CACHE", "1")
    from ._util import code_version, machine

    if args.from_json:
        with open(args.from_json) as f:
            meta = json.load(f)
        rows = meta.pop("rows")
        cameras = sorted({r["camera"] for r in rows})
        meta["detection_error"] = {c: detection_error_px(args.data, c) for c in cameras}
        meta["reference_factor"] = reference_factors()
        meta["detection_error_at"] = code_version()
        return _write(table(rows, meta), meta, rows, args.out)

    lengths, height = reference_inputs(args.data)
    meta = {"commit": code_version(), "data": os.path.abspath(args.data), "height_m": height,
            "cpus": os.cpu_count(), "load_start": os.getloadavg()[0],
            "segment_lengths_m": lengths,
            "reference_gap_mm": {c: reference_gap(args.data, c) for c in args.cameras},
            "detection_error": {c: detection_error_px(args.data, c) for c in args.cameras},
            "reference_factor": reference_factors()}
    rows = []
    with tempfile.TemporaryDirectory(prefix="gaitjax-real-") as tmp:
        segments = os.path.join(tmp, "segments.json")
        with open(segments, "w") as f:
            json.dump(lengths, f, indent=1)
        try:
            for camera in args.cameras:
                for run in args.runs:
                    print(f"[real_trial] {camera} {run} ...", file=sys.stderr, flush=True)
                    rows.append(one(args.data, camera, run, segments, height, tmp, args.timeout, args.cache,
                                    lengths))
                    print(f"[real_trial] {camera} {run}: {rows[-1]['status']} ({rows[-1]['wall_s']:.0f} s)",
                          file=sys.stderr, flush=True)
        except KeyboardInterrupt:                    # keep the runs that finished
            meta["interrupted_after_runs"] = len(rows)
            print(f"[real_trial] interrupted: writing the {len(rows)} run(s) that finished", file=sys.stderr)
    meta["load_end"] = os.getloadavg()[0]
    meta["machine"] = machine()
    return _write(table(rows, meta), meta, rows, args.out)


def _write(md: str, meta: dict, rows: list[dict], out: str) -> int:
    """Print the table and write ``REAL_TRIAL.md`` and ``real_trial.json`` into ``out`` (each whole or
    not at all)."""
    print(md)
    os.makedirs(out, exist_ok=True)
    for name, text in (("REAL_TRIAL.md", md), ("real_trial.json", json.dumps(
            dict(meta, rows=rows), indent=1, default=str) + "\n")):
        path = os.path.join(out, name)
        with open(path + ".tmp", "w") as f:
            f.write(text)
        os.replace(path + ".tmp", path)
    print(f"[real_trial] wrote {out}/REAL_TRIAL.md, real_trial.json", file=sys.stderr)
    return 0
