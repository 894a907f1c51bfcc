"""``gaitjax score RESULT_DIR``: a reconstruction against a 3-D reference of the same frames, in
its camera's frame (a TRC file's markers, or a triangulation from other calibrated cameras)."""

from __future__ import annotations

import argparse
import csv
import json
import os
from pathlib import Path

import numpy as np

from .._data.calibration import camera_of_folder, is_calibration, read_calibration, select_camera
from .._data.formats import detect
from .._data.model_json import read_json
from .._data.openpose import FOOT_INDEX
from .._data.triangulate import keypoint_joints, triangulate_folders
from .._data.trc import POSE2SIM_AXES, axes_matrix, read_trc, to_world, trc_joints
from .._errors import InputError
from .._export.trc import MARKERS as TRC_MARKERS
from .._model.body import FOOT_POINTS, JOINTS
from .._scoring import score, score_feet
from ._common import log, nonneg_float, print_json, read_feet3d, write_files


def add_parser(sub) -> None:
    p = sub.add_parser(
        "score",
        help="score a reconstruction against a 3-D reference (a TRC file, or other cameras triangulated)",
        description="Read a reconstruction folder (joints3d.npz or joints3d.csv, as 'gaitjax reconstruct' writes "
        "them: the camera frame, metres), bring a 3-D reference of the same frames into that camera's frame with "
        "the calibration's extrinsics, and report the absolute, root-relative (pelvis-aligned) and PA (per-frame "
        "Procrustes) MPJPE, per joint too. Frames where either has a NaN joint are skipped and counted. Writes "
        "score.json into RESULT_DIR (or --out).",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("result", metavar="RESULT_DIR", help="a reconstruction folder (joints3d.npz or joints3d.csv)")
    ref = p.add_mutually_exclusive_group(required=True)
    ref.add_argument("--reference", metavar="REF.trc", default=None,
                     help="3-D markers in the world (TRC, e.g. Pose2Sim's pose-3d/*.trc); the joints from "
                     "--marker-map")
    ref.add_argument("--reference-cameras", metavar="[NAME=]DIR", nargs="+", default=None,
                     help="OpenPose folders of other calibrated cameras (synchronised, the i-th file of each the same "
                     "instant), triangulated into the reference; NAME is the camera's in --camera, else the one "
                     "whose name starts the folder's (cam01_json is cam_01)")
    p.add_argument("--camera", required=True, metavar="CALIB.toml",
                   help="the calibration with the cameras' poses (Pose2Sim's / Anipose's .toml, world z up)")
    p.add_argument("--camera-name", metavar="NAME", default=None,
                   help="the reconstruction's camera in --camera (needed when it holds several)")
    p.add_argument("--frames-offset", type=int, default=0, metavar="N",
                   help="the reconstruction's frame f is the reference's frame f + N (0: the reference's first "
                   "frame, e.g. TRC Frame# 1, is the first keypoint file)")
    p.add_argument("--reference-axes", default=POSE2SIM_AXES, metavar="AXES",
                   help="the world axis of the TRC's X, Y, Z (Pose2Sim: YZX, its Y up; '-' flips one)")
    p.add_argument("--marker-map", metavar="FILE.json", default=None,
                   help='the TRC marker behind each joint, {"NCK": ["RShoulder", "LShoulder"], "RSH": "RShoulder", '
                   "...} (a pair: its midpoint); default: Pose2Sim's names, NCK and PEL the shoulders' and hips' "
                   "midpoints")
    p.add_argument("--reference-format", choices=("auto", "openpose", "body25b"), default="auto",
                   help="the layout of --reference-cameras' files (openpose: BODY_25)")
    p.add_argument("--min-confidence", type=nonneg_float, default=0.1,
                   help="--reference-cameras: keypoints below this confidence are not seen")
    p.add_argument("--out", default=None, metavar="DIR", help="folder of score.json (default: RESULT_DIR)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout, nothing else")
    p.add_argument("--quiet", action="store_true", help="no log on stderr")
    p.set_defaults(func=run)


def read_joints3d(folder: str | os.PathLike) -> np.ndarray:
    """``float64[frames, 14, 3]`` of a reconstruction folder: ``joints3d.npz``'s ``joints3d``, else
    ``joints3d.csv`` (``frame,joint,x,y,z[,inferred]``)."""
    folder = Path(folder)
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (give the folder 'gaitjax reconstruct' wrote)")
    npz = folder / "joints3d.npz"
    if npz.is_file():
        try:
            with np.load(npz) as z:
                x = np.asarray(z["joints3d"], dtype=np.float64)
        except (OSError, ValueError, KeyError) as err:
            raise InputError(f"{npz}: cannot read joints3d: {err}") from None
        if x.ndim != 3 or x.shape[1:] != (len(JOINTS), 3):
            raise InputError(f"{npz}: joints3d has shape {list(x.shape)}, expected [frames, 14, 3]")
        return x
    path = folder / "joints3d.csv"
    if not path.is_file():
        raise InputError(f"{folder}: no joints3d.npz or joints3d.csv")
    try:
        rows = list(csv.reader(path.read_text(encoding="utf-8").splitlines()))
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: cannot read: {err}") from None
    if not rows or [c.strip() for c in rows[0]][:5] != ["frame", "joint", "x", "y", "z"]:
        raise InputError(f"{path}: expected the header frame,joint,x,y,z (then reconstruct's inferred column, if any)")
    data: dict = {}
    for i, r in enumerate(rows[1:], start=2):
        try:
            f, j, xyz = int(r[0]), JOINTS.index(r[1].strip()), [float(v) for v in r[2:5]]
        except (ValueError, IndexError):
            raise InputError(f"{path} line {i}: expected frame,joint,x,y,z with a joint of "
                             f"{', '.join(JOINTS)}") from None
        if f < 0 or len(xyz) != 3:
            raise InputError(f"{path} line {i}: expected frame,joint,x,y,z with a frame >= 0")
        data[f, j] = xyz
    n = 1 + max(f for f, _ in data) if data else 0
    x = np.full((n, len(JOINTS), 3), np.nan)
    for (f, j), v in data.items():
        x[f, j] = v
    return x


def _camera_folders(specs: list[str], cameras: dict) -> list[tuple]:
    """``(CalibratedCamera, folder)`` of each ``[NAME=]DIR``."""
    out = []
    for spec in specs:
        name, _, folder = spec.rpartition("=") if "=" in spec and not os.path.isdir(spec) else ("", "", spec)
        if name:
            cam = select_camera(cameras, name, "--reference-cameras")
        else:
            cam = camera_of_folder(cameras, folder)
            if cam is None:
                raise InputError(f"--reference-cameras {spec}: no one camera of the calibration starts the folder's "
                                 f"name: give NAME=DIR (names: {', '.join(cameras)})")
        out.append((cam, folder))
    if len({c.name for c, _ in out}) != len(out):
        raise InputError("--reference-cameras: a camera is given twice")
    return out


def _layout(folders, fmt: str) -> str:
    if fmt != "auto":
        return "body25" if fmt == "openpose" else fmt
    kinds = {f: detect(f) for f in folders}
    bad = [f"{f} ({k})" for f, k in kinds.items() if k not in ("openpose", "body25b")]
    if bad:
        raise InputError(f"--reference-cameras: not OpenPose folders: {', '.join(bad)}")
    if len(set(kinds.values())) > 1:
        raise InputError("--reference-cameras: the folders mix layouts ("
                         + ", ".join(f"{f}: {k}" for f, k in kinds.items()) + ")")
    k = next(iter(kinds.values()))
    return "body25" if k == "openpose" else k


def reference_joints(args, cameras: dict, camera) -> tuple[np.ndarray, dict, np.ndarray | None]:
    """The reference ``[frames, 14, 3]`` in ``camera``'s frame, what it is (for score.json), and its
    feet ``[frames, 4, 3]`` (``FOOT_POINTS``: the TRC's ``RHeel``, ``RBigToe``, ... markers, or the
    cameras' triangulated heels and big toes), None where it has none."""
    if args.reference is not None:
        axes_matrix(args.reference_axes)
        markers = None
        if args.marker_map is not None:
            markers = read_json(args.marker_map, "marker map")
            if not isinstance(markers, dict):
                raise InputError(f"{args.marker_map}: a marker map is an object {{joint: marker or [two markers]}}")
        trc = read_trc(args.reference)
        world = to_world(trc_joints(trc, markers), args.reference_axes)
        names = [TRC_MARKERS[k] for k in FOOT_POINTS]
        feet = None
        if all(n in trc.markers for n in names):
            feet = camera.to_camera(to_world(np.stack([trc.marker(n) for n in names], 1), args.reference_axes))
        return camera.to_camera(world), {"kind": "trc", "file": os.fspath(args.reference),
                                         "axes": args.reference_axes, "marker_map": args.marker_map}, feet
    pairs = _camera_folders(args.reference_cameras, cameras)
    layout = _layout([f for _, f in pairs], args.reference_format)
    kp = triangulate_folders([f for _, f in pairs], [c for c, _ in pairs], layout, args.min_confidence)
    return camera.to_camera(keypoint_joints(kp, layout)), {
        "kind": "triangulated", "cameras": [c.name for c, _ in pairs], "folders": [f for _, f in pairs],
        "layout": layout, "includes_scored_camera": camera.name in [c.name for c, _ in pairs]}, \
        camera.to_camera(kp[:, list(FOOT_INDEX)])


def text_lines(s: dict) -> list[str]:
    """The short table of a score."""
    fr, ref = s["frames"], s["reference"]
    what = ref["file"] if ref["kind"] == "trc" else "triangulated from " + ", ".join(ref["cameras"])
    lines = [f"{s['camera']} against {what}: {fr['scored']} of {fr['reconstruction']} frames scored "
             f"({fr['skipped_reconstruction']} NaN in the reconstruction, {fr['skipped_reference']} in the reference, "
             f"{fr['unmatched']} without a reference frame)",
             f"MPJPE {s['mpjpe_mm']:.1f} mm, root-relative {s['rootrel_mpjpe_mm']:.1f} mm, PA {s['pa_mpjpe_mm']:.1f} mm, "
             f"root {s['root_error_mm']:.1f} mm, gross {100 * s['gross_error_rate']:.1f} %",
             "joint   MPJPE  root-rel     PA (mm)"]
    lines += [f"{j:<5} {v['mpjpe']:7.1f} {v['rootrel']:9.1f} {v['pa']:6.1f}" for j, v in s["per_joint_mm"].items()]
    if "feet" in s:
        f = s["feet"]
        fmt = lambda v, u: "-" if v is None else f"{v:.1f}{u}"  # noqa: E731
        lines.append("feet: heels and big toes " + ", ".join(
            f"{k} {fmt(v['mm'], ' mm')} ({fmt(v['from_ankle_mm'], ' mm')} from its ankle)" for k, v in f["points"].items())
                     + f"; ankle angle RMSE right {fmt(f['ankle_rmse_deg']['r'], ' deg')}, left "
                     f"{fmt(f['ankle_rmse_deg']['l'], ' deg')}")
    return lines


def run(args) -> int:
    if not is_calibration(args.camera):
        raise InputError(f"--camera {args.camera}: score needs the cameras' poses, a calibration .toml")
    cameras = read_calibration(args.camera)
    camera = select_camera(cameras, args.camera_name, str(args.camera))
    joints = read_joints3d(args.result)
    reference, what, reference_feet = reference_joints(args, cameras, camera)
    result = {"result": os.fspath(args.result), "camera": camera.name, "frames_offset": args.frames_offset,
              "reference": what}
    result.update(score(joints, reference, args.frames_offset))
    feet = read_feet3d(Path(args.result) / "joints3d.npz", len(joints))
    if feet is not None and reference_feet is not None:
        result["feet"] = score_feet(joints, feet, reference, reference_feet, args.frames_offset)
    out = Path(args.out if args.out is not None else args.result)
    write_files(out, {"score.json": json.dumps(result, indent=2) + "\n"})
    if args.json:
        print_json(result)
    else:
        print("\n".join(text_lines(result) + [f"wrote {out / 'score.json'}"]))
    log(f"scored {result['frames']['scored']} frames", args.quiet or args.json)
    return 0
