"""One run of the end-to-end benchmark (``e2e``): ``python benchmarks/_e2e_child.py SPEC``.

Run as a script (not ``-m``), so that ``PYTHONPATH`` picks the gaitjax under test: the current
tree or a baseline checkout.  It imports nothing from ``benchmarks``.

SPEC is JSON ``{walk, view, sigma, fps, frames, chain, full_check}``: the CMU walk of
``tests/data/cmu`` from file frame 10 (or the BVH file ``bvh`` with the joint map ``joint_map``
from file frame ``start``, which ``e2e`` fills in for a Bandai walk), ``frames`` frames at ``fps``, seen from ``view`` at 2-D
noise ``sigma`` px, written as OpenPose JSON with the side files ``gaitjax reconstruct`` takes;
``height``: ``--height`` (m) instead of the true ``--segments``; ``chain`` > 1 repeats the walk forwards and backwards in time (continuous positions at every
join) to make a long recording.  Then ``gaitjax reconstruct`` runs twice in this process with
its defaults: the first (``cold``) compiles, the second (``warm``) is what a long recording
pays per frame (``runs: 1``: once, cold, for the longest recordings).  With ``full_check`` a third run takes the full (unbounded) DP, refinement
included (the second pass's knowledge is read off the first pass's refined answer), whose
optimum the benchmark compares; with ``astar`` two more take
``--solver both --no-refine`` (the A* cross-check; the second's times count).  Prints one JSON
line.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import resource
import sys
import tempfile
import time


def _export(spec: dict, folder: str, root: str) -> int:
    import numpy as np

    from gaitjax._data.bvh_joints import load_bvh_joints
    from gaitjax._data.mocap import mocap_sequence
    from gaitjax._pipeline import Observations
    from gaitjax.cli.evaluate import export_files

    path = spec.get("bvh") or os.path.join(root, "tests", "data", "cmu", f"{spec['walk']}.bvh")
    bvh = load_bvh_joints(path, spec.get("joint_map", "cmu-daz"), units="cm", fps=spec["fps"],
                          start_frame=spec.get("start", 10), frames=spec["frames"])
    seq, _ = mocap_sequence(bvh, spec["view"], distance=5.0, height=1.2, focal_px=1000.0,
                            noise_px=spec["sigma"], seed=0)
    j2, h2 = seq.joints2d, seq.head2d
    if spec.get("chain", 1) > 1:
        parts = [(j2, h2) if i % 2 == 0 else (j2[::-1], h2[::-1]) for i in range(spec["chain"])]
        j2, h2 = np.concatenate([p[0] for p in parts]), np.concatenate([p[1] for p in parts])
    obs = Observations(j2, h2, seq.fps)
    for name, text in export_files(seq, obs).items():
        path = os.path.join(folder, name)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
    return obs.frames


def _reconstruct(folder: str, out: str, fps: float, extra: list, height: float | None = None) -> tuple[float, dict]:
    from gaitjax.cli import main

    lengths = ["--segments", os.path.join(folder, "segments.json")] if height is None else ["--height", f"{height:g}"]
    argv = ["reconstruct", os.path.join(folder, "keypoints"), "--camera", os.path.join(folder, "camera.json"),
            *lengths, "--head-model",
            os.path.join(folder, "head_model.json"), "--fps", f"{fps:g}", "--out", out, "--json", "--quiet", *extra]
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        rc = main(argv)
    wall = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"reconstruct exited {rc}")
    return wall, json.loads(buf.getvalue().strip().splitlines()[-1])


def main(spec: dict) -> dict:
    t0 = time.perf_counter()
    import warnings

    warnings.simplefilter("ignore")
    root = spec["root"]
    import gaitjax
    import gaitjax.cli

    import_s = time.perf_counter() - t0

    with tempfile.TemporaryDirectory(prefix="gaitjax-e2e-") as tmp:
        t_exp = time.perf_counter()
        frames = _export(spec, os.path.join(tmp, "in"), root)
        t_exp = time.perf_counter() - t_exp
        h = spec.get("height")
        cold, res = _reconstruct(os.path.join(tmp, "in"), os.path.join(tmp, "o1"), spec["fps"], [], h)
        warm = cold
        if spec.get("runs", 2) > 1:
            warm, res = _reconstruct(os.path.join(tmp, "in"), os.path.join(tmp, "o2"), spec["fps"], [], h)
        out = {"spec": spec, "gaitjax": os.path.dirname(gaitjax.__file__), "frames": frames, "export_s": t_exp,
               "import_s": import_s,
               "cold_s": cold, "warm_s": warm, "timings": res.get("timings_s", {}), "cost": res["cost"],
               "path": res["path"], "m_max": max(res["candidates_per_frame"]),
               "m_median": sorted(res["candidates_per_frame"])[frames // 2]}
        if spec.get("astar"):
            # The opt-in cross-check, twice so that its kernels are compiled: what it costs
            # against the DP in the same run.
            for k in range(2):
                _, both = _reconstruct(os.path.join(tmp, "in"), os.path.join(tmp, f"a{k}"), spec["fps"],
                                       ["--solver", "both", "--no-refine"])
            out["astar"] = {"timings": both.get("timings_s", {}), "cost": both["astar"]["cost"],
                            "nodes_expanded": both["astar"]["nodes_expanded"],
                            "dp_cost": both.get("exact_cost", both["cost"])}
        if spec.get("full_check"):
            # with the refinement: the second pass's problem is built on the first's refined
            # answer (the walker's traits), so without it the two runs solve different problems
            _, full = _reconstruct(os.path.join(tmp, "in"), os.path.join(tmp, "o3"), spec["fps"], ["--dp", "full"])
            out["full_cost"], out["full_path"] = full["cost"], full["path"]
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    out["seconds"] = time.perf_counter() - t0
    return out


if __name__ == "__main__":
    print(json.dumps(main(json.loads(sys.argv[1]))))
