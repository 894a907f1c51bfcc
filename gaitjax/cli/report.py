"""``gaitjax report RESULT_DIR``: the gait analysis of a reconstruction folder again, report.html and
the gait files (``_export/outputs.py``), from its ``joints3d.npz`` and ``result.json``."""

from __future__ import annotations

import json
import os
import zipfile
from pathlib import Path

import numpy as np

from .._errors import InputError
from .._export.outputs import gait_files
from .._gait.analysis import analyse_gait
from .._model.body import FOOT_POINTS
from .._model.floor import Floor
from ._common import log, read_feet3d, write_files


def add_parser(sub) -> None:
    p = sub.add_parser(
        "report",
        help="rebuild report.html and the gait files of a reconstruction folder",
        description="Read RESULT_DIR/joints3d.npz and RESULT_DIR/result.json (written by 'gaitjax reconstruct'), run "
        "the gait analysis again (the floor of result.json where it has one, else estimated from the stance ankles) "
        "and write report.html, gait.csv, angles.mot, joints.trc, joints.bvh and joints.c3d (with ezc3d) into --out. "
        "A walk too short for one gait cycle, or a floor that cannot be estimated, is a one-line error and nothing "
        "is written.",
    )
    p.add_argument("result_dir", metavar="RESULT_DIR", help="a folder written by 'gaitjax reconstruct'")
    p.add_argument("--out", default=None, help="output folder (default: RESULT_DIR)")
    p.add_argument("--quiet", action="store_true", help="no log on stderr")
    p.set_defaults(func=run)


def load_result(folder: str) -> tuple[np.ndarray, float, dict, np.ndarray | None]:
    """``(joints3d [N, 14, 3] camera frame, fps, result.json, feet3d [N, 4, 3] or None)`` of a
    reconstruction folder; InputError naming the file that is missing or unreadable."""
    d = Path(folder)
    if not d.is_dir():
        raise InputError(f"{folder}: not a folder (give the --out folder of 'gaitjax reconstruct')")
    npz, js = d / "joints3d.npz", d / "result.json"
    for f in (npz, js):
        if not f.is_file():
            raise InputError(f"{f}: missing (give the --out folder of 'gaitjax reconstruct')")
    try:
        with np.load(npz) as z:
            joints, fps = np.asarray(z["joints3d"], dtype=np.float64), float(z["fps"])
    except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
        raise InputError(f"{npz}: not a reconstruction's joints3d.npz ({exc})") from None
    try:
        result = json.loads(js.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{js}: not readable JSON ({exc})") from None
    if joints.ndim != 3 or joints.shape[1:] != (14, 3):
        raise InputError(f"{npz}: joints3d has shape {joints.shape}, expected [frames, 14, 3]")
    return joints, fps, result, read_feet3d(npz, len(joints))


def run(args) -> int:
    joints, fps, result, feet = load_result(args.result_dir)
    fl = result.get("floor")
    floor = None if not fl else Floor.from_normal(fl["up"], fl.get("camera_height_m"))
    swaps = result.get("gait", {}).get("leg_swap_frames")
    mask = None
    if swaps is not None:
        mask = np.zeros(len(joints), dtype=bool)
        mask[[i for i in swaps if 0 <= i < len(joints)]] = True
    heels = result.get("gait", {}).get("events_from") == "heels"          # as reconstruct's --events-from
    gait = analyse_gait(joints, fps, floor, None if feet is None else dict(zip(FOOT_POINTS, np.moveaxis(feet, 1, 0))),
                        swaps=mask, feet_in_events=heels)
    name = os.path.basename(os.path.normpath(str(result.get("input", args.result_dir))))
    title = f"{name}: {len(joints)} frames at {fps:g} fps"
    files = gait_files(gait, title)
    out = Path(args.out if args.out is not None else args.result_dir)
    write_files(out, files)
    log(f"wrote {out}/" + ", ".join(files), args.quiet)
    return 0
