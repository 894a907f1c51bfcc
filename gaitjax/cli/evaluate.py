"""``gaitjax evaluate FILE.bvh``: the whole chain on real motion capture, against its truth."""

from __future__ import annotations

import argparse
import dataclasses
import io
import os

import numpy as np

from .._data.corruption import DETECTORS, GOOD_CONFIDENCE, corrupt, detector_view
from .._data.detector_real import measured_view
from .._data.bvh_joints import AUTO, PRESETS, UNITS, load_bvh_joints
from .._data.mocap import mocap_sequence, segment_length_spread
from .._data.model_json import camera_json, head_model_json, segments_json
from .._data.openpose import openpose_frames
from .._data.walker import VIEWS
from .._errors import InputError
from .._model.body import JOINT_INDEX
from .._metrics import evaluate
from .._pipeline import Observations
from .._report.figures import stick_figure_png
from .._report.tables import per_joint_markdown
from ._common import (Run, add_output_flags, astar_exact_difference, float_where, int_at_least, make_dir,
                      nonneg_float, observed_report, output_dir, positive_float, summary_lines, write_files)
from ._continuous import add_continuous_flags, continuous_outputs
from ._options import INTERPRET, REFINE, ROOT, add_flags, settings_from

#: The settings this command's flags set.
FLAGS = INTERPRET + ROOT + REFINE


#: Default first file frame: CMU walks ease out of the rest pose over their first frames
#: (hands move ~25 m/s at 120 fps in frames 1-5 of 07_03).
DEFAULT_START_FRAME = 10


def units_arg(text: str):
    if text in UNITS:
        return text
    try:
        return positive_float(text)
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"expected one of {', '.join(UNITS)} or metres per file unit, got {text!r}") from None


#: ``--pitch``: degrees below the horizontal, or "aim"; ``--missing``, ``--outliers``: shares.
pitch_arg = float_where(lambda v: abs(v) < 80, "degrees in (-80, 80) or 'aim'", ("aim",))
share = float_where(lambda v: 0.0 <= v < 1.0, "a share in [0, 1)")


def add_capture_arguments(p) -> None:
    """Options that turn a BVH file into the observations of a virtual camera."""
    p.add_argument("bvh", metavar="FILE.bvh", help="motion capture in BVH format")
    p.add_argument("--view", default="front-right", metavar="VIEW",
                   help=f"camera: {' | '.join(f'{k} (yaw {v:g})' for k, v in VIEWS.items())} | a yaw in degrees "
                   "(the walking direction is the pelvis' travel)")
    p.add_argument("--yaw", type=float, default=None, metavar="DEG",
                   help="camera yaw from the walking direction (0: walking towards the camera, 90: the walker's "
                   "right side, 180: walking away); replaces --view")
    p.add_argument("--distance", type=positive_float, default=5.0,
                   help="camera distance from the mid-walk pelvis, horizontally (m)")
    p.add_argument("--camera-height", "--height", dest="height", type=float, default=1.2, metavar="M",
                   help="camera height above the ground (m)")
    p.add_argument("--pitch", type=pitch_arg, default=0.0, metavar="DEG",
                   help="camera pitch below the horizontal (degrees), or 'aim' to look at the mid-walk pelvis")
    p.add_argument("--focal-px", type=positive_float, default=1000.0, help="focal length (px), image 1280 x 720")
    p.add_argument("--noise-px", type=nonneg_float, default=0.0, help="Gaussian pixel noise (std, px)")
    p.add_argument("--seed", type=int, default=0, help="seed of the pixel noise (and of --missing, --outliers)")
    p.add_argument("--missing", type=share, default=0.0, metavar="SHARE",
                   help="drop this share of the keypoints (a detector's misses; confidence 0)")
    p.add_argument("--outliers", type=share, default=0.0, metavar="SHARE",
                   help="throw this share of the keypoints 20-60 px off, with confidence U(0.1, 0.5) (the other "
                   "points get U(0.6, 1))")
    p.add_argument("--detector", choices=tuple(DETECTORS), default="anatomical",
                   help="what the 2-D points mark: the joint centres (anatomical), or what a detector calls the "
                   "joints (synthetic-openpose: hips 4 cm and shoulders 3 cm outside the joint centres, the neck "
                   "between the shoulders, with noise of 1 %% of the person's image height smoothed over a Gaussian "
                   "of 3 frames; openpose-real: OpenPose BODY_25B as measured on four real cameras "
                   "(benchmarks/DETECTOR_ERROR.md): per-point bias and noise on the near and far side, heavy tails, "
                   "correlated over 0.095 s, a whole-body shift, left/right swaps, missing points and confidences, "
                   "NCK and PEL the midpoints of the shoulders and hips; seeded by --seed). The truth and the "
                   "segment lengths stay the anatomical ones; --noise-px, --missing and --outliers come on top")
    p.add_argument("--detector-noise", type=nonneg_float, default=argparse.SUPPRESS, metavar="SHARE",
                   help="the detector's noise (std per image axis) as a share of the person's image height, "
                   "replacing the detector's own (default: 0.01 for synthetic-openpose, 0.00988 for openpose-real, "
                   "whose per-point spreads scale with it; 0 for anatomical)")
    p.add_argument("--detector-noise-frames", type=nonneg_float, default=argparse.SUPPRESS, metavar="S",
                   help="std (frames) of the Gaussian that smooths the detector's noise in time, replacing the "
                   "detector's own (default: 3 for synthetic-openpose; 0: white; openpose-real keeps its measured "
                   "correlation time and refuses this option)")
    p.add_argument("--start-frame", type=int_at_least(0), default=DEFAULT_START_FRAME,
                   help="first frame of the file used (frame 0 of CMU files is a rest pose)")
    p.add_argument("--frames", type=int_at_least(3), default=60, help="number of frames, at --fps")
    p.add_argument("--fps", type=positive_float, default=30.0,
                   help="frame rate to resample to (every n-th frame, or slerp between frames)")
    p.add_argument("--skeleton", choices=(AUTO,) + tuple(PRESETS), default=AUTO,
                   help="built-in joint map from the 14 joints to the file's joint names; auto: the one whose "
                   "names the file has")
    p.add_argument("--joint-map", metavar="FILE", default=None,
                   help='JSON joint map {"NCK": "<BVH joint>", ...} (replaces --skeleton)')
    p.add_argument("--units", type=units_arg, default="cm", help="file length unit: cm | m | mm | in | metres per unit")


def load_capture(args):
    """(SyntheticSequence, BvhJoints, MocapView) of the options of ``add_capture_arguments``."""
    if args.joint_map is not None and not os.path.isfile(args.joint_map):
        raise InputError(f"--joint-map {args.joint_map}: no such file")
    jmap = args.joint_map if args.joint_map is not None else args.skeleton
    bvh = load_bvh_joints(args.bvh, jmap, units=args.units, fps=args.fps,
                          start_frame=args.start_frame, frames=args.frames)
    seq, view = mocap_sequence(bvh, args.view if args.yaw is None else args.yaw, distance=args.distance,
                               height=args.height, focal_px=args.focal_px, noise_px=args.noise_px, seed=args.seed,
                               pitch_deg=args.pitch)
    return seq, bvh, view


def detector_of(args):
    """The ``DetectorProfile`` of ``--detector`` with ``--detector-noise[-frames]`` applied."""
    profile = DETECTORS[getattr(args, "detector", "anatomical")]
    given = {"noise_share": getattr(args, "detector_noise", None), "noise_frames": getattr(args, "detector_noise_frames", None)}
    return dataclasses.replace(profile, **{k: v for k, v in given.items() if v is not None})


def detected(seq, args):
    """The joints' and head points' pixels as ``--detector`` reports them, what the result says of
    the detector (None for the anatomical points without noise), and the detector's confidences
    of the joints and head points (None: the profile draws none)."""
    profile = detector_of(args)
    if profile == DETECTORS["anatomical"]:
        return seq.joints2d, seq.head2d, None, None, None
    cj = ch = None
    if profile.measured is None:
        j2, h2, sigma = detector_view(seq.camera, seq.joints3d, seq.head3d, seq.joints2d, seq.head2d, profile,
                                      20_000 + args.seed)
    else:
        j2, h2, cj, ch, sigma = measured_view(seq.camera, seq.joints3d, seq.head3d, seq.joints2d, seq.head2d,
                                              profile, 20_000 + args.seed, seq.fps)
    info = {"name": getattr(args, "detector", "anatomical"),
            **{k: v for k, v in dataclasses.asdict(profile).items() if k != "measured"},
            "noise_px_mean": float(np.mean(sigma)), "noise_px_range": [float(sigma.min()), float(sigma.max())]}
    if cj is not None:
        info["measured"] = "benchmarks/detector_error.json, section profile"
        info["missing_share"] = float(np.mean(np.concatenate([cj, ch[:, 1:]], 1) == 0))
    return j2, h2, info, cj, ch


def observations(seq, args) -> Observations:
    """The observations of a capture: the points ``--detector`` reports (with its confidences and
    misses, if it draws them), with ``--missing`` and ``--outliers`` applied on top (a head point
    that shares the neck's pixels shares its fate)."""
    joints2d, head2d, _, cj, ch = detected(seq, args)
    midpoint = detector_of(args).neck == "shoulders"        # the detector's neck, as its format's reader says
    if not (args.missing or args.outliers):
        return Observations(joints2d, head2d, seq.fps, cj, ch, neck_midpoint=midpoint)
    both = np.concatenate([joints2d, head2d[:, 1:]], 1)
    pts, conf = corrupt(both, args.missing, args.outliers, 10_000 + args.seed)
    if cj is not None:
        own = np.concatenate([cj, ch[:, 1:]], 1)
        conf = np.where(own == 0, 0.0, np.where(conf >= GOOD_CONFIDENCE[0], own, conf))
    j = pts.shape[1] - head2d.shape[1] + 1
    head, hconf = np.concatenate([pts[:, :1], pts[:, j:]], 1), np.concatenate([conf[:, :1], conf[:, j:]], 1)
    return Observations(pts[:, :j], head, seq.fps, conf[:, :j], hconf, neck_midpoint=midpoint)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "evaluate",
        help="evaluate the chain on real motion capture (BVH) seen by a virtual camera",
        description="Forward kinematics of a BVH file -> the 14 joints -> a virtual pinhole "
        "camera -> 2-D points (optionally noisy) -> the whole chain -> the metrics of "
        "'gaitjax demo --json', plus per-limb label accuracy. Segment lengths are measured from "
        "the capture (mean over frames); the head is rigid in the neck joint's frame.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    add_capture_arguments(p)
    add_flags(p, "evaluate", ROOT, extra_choices={"candidates.root": ("oracle",)},
              help={"candidates.root": "neck position: the head pose's (pnp), the head pose's slid along its "
                    "ray to fit the rigid torso (torso), or the true one (oracle: separates head-pose error "
                    "from the rest)"})
    p.add_argument("--export-openpose", metavar="DIR", default=None,
                   help="also write the 2-D points as OpenPose BODY_25 JSON (DIR/keypoints/) with "
                   "camera.json, segments.json and head_model.json, the inputs of 'gaitjax reconstruct'")
    add_flags(p, "evaluate", INTERPRET)
    add_output_flags(p, "gaitjax-eval")
    add_continuous_flags(p, "evaluate")
    p.set_defaults(func=run)


def export_files(seq, obs) -> dict[str, str]:
    """The files of ``--export-openpose``: keypoints/ (with the capture's heels and big toes where
    it has them, ``BvhJoints.feet``) and the side files reconstruct takes."""
    files = {f"keypoints/{k}": v for k, v in openpose_frames(obs.joints2d, obs.head2d, confidence=obs.confidence,
                                                             head_confidence=obs.head_confidence,
                                                             feet2d=seq.feet2d).items()}
    files["camera.json"] = camera_json(seq.camera)
    files["segments.json"] = segments_json(seq.body)
    files["head_model.json"] = head_model_json(seq.head)
    return files


def reconstruct_command(export_dir: str, fps: float, args, noise_floor: float = 0.0, feet: dict | None = None,
                        girdles: str = "hold") -> str:
    """The ``reconstruct`` command that runs the same on the OpenPose export (``noise_floor``: the
    share of the person's image height evaluate floored the pixel noise at; ``feet``: the
    capture's foot lengths, ``measured_foot_lengths``; ``girdles``: evaluate's choice, which
    reconstruct is told where it is not reconstruct's default)."""
    d = export_dir.rstrip("/")
    return (f"gaitjax reconstruct {d}/keypoints --camera {d}/camera.json --segments {d}/segments.json "
            f"--head-model {d}/head_model.json --fps {fps:g} --solver {args.solver} --rules {args.rules} "
            f"--root {'torso' if args.root == 'torso' else 'pnp'} "
            f"--merge-mm {args.merge_mm:g} --stance-weight {args.stance_weight:g} --traits {args.traits} "
            f"--noise-floor {100 * noise_floor:g}"
            + (f" --k {args.k}" if args.k is not None else "") + (" --no-refine" if args.no_refine else "")
            + ("" if girdles == "hold" else f" --girdles {girdles}")
            + ("" if getattr(args, "trait_rounds", 0) == 0 else f" --trait-rounds {args.trait_rounds}")
            + ("" if feet is None else " --foot-lengths "
               + " ".join(f"{feet[k]:.5f}" for k in ("ankle_heel", "ankle_toe", "heel_toe"))))


def measured_foot_lengths(seq) -> dict | None:
    """The capture's foot lengths (m; medians over frames, both feet), or None without feet."""
    if seq.feet3d is None:
        return None
    f, x = seq.feet3d, seq.joints3d
    d = lambda a, b: np.linalg.norm(a - b, axis=-1)  # noqa: E731
    ak = {s: x[:, JOINT_INDEX[f"{s}AK"]] for s in "RL"}
    return {"ankle_heel": float(np.median(np.concatenate([d(f[:, 0], ak["R"]), d(f[:, 2], ak["L"])]))),
            "ankle_toe": float(np.median(np.concatenate([d(f[:, 1], ak["R"]), d(f[:, 3], ak["L"])]))),
            "heel_toe": float(np.median(np.concatenate([d(f[:, 0], f[:, 1]), d(f[:, 2], f[:, 3])])))}


def evaluate_settings(args, **fixed):
    """``evaluate``'s ``Settings`` of its parsed ``args``: ``--noise-floor`` defaults to 1 % of
    the person's image height where ``--detector`` names a detector profile (its points are a
    detector's), to none on the anatomical points (the synthetic camera's exact pixels)."""
    floor = getattr(args, "noise_floor", None)
    if floor is None:
        floor = 0.0 if getattr(args, "detector", "anatomical") == "anatomical" else 1.0
    refine = dict(fixed.pop("refine", {}), noise_floor=floor / 100.0)
    return settings_from(args, "evaluate", FLAGS, refine=refine, **fixed)


def run(args) -> int:
    run_ = Run(args, "gaitjax-eval")
    export = None
    if args.export_openpose is not None:
        export = output_dir(args.export_openpose, "unused")
    settings = evaluate_settings(args, candidates={"root": "torso" if args.root == "torso" else "pnp"})
    seq, bvh, view = load_capture(args)
    obs = observations(seq, args)
    neck = seq.joints3d[:, 0] if args.root == "oracle" else None
    interp = run_.interpret(obs, seq.body, seq.camera, seq.head, settings, neck=neck, truth=seq.joints3d)
    result = {"file": os.fspath(args.bvh), "view": seq.view, "noise_px": seq.noise_px, "seed": args.seed,
              "missing": args.missing, "outliers": args.outliers,
              "fps": seq.fps, "start_frame": args.start_frame, "root": args.root, "k": args.k,
              "solver": args.solver, "rules": args.rules, "distance_m": args.distance,
              "camera_height_m": args.height, "pitch_deg": args.pitch, "focal_px": args.focal_px,
              "skeleton": bvh.preset if bvh.preset is not None else os.fspath(args.joint_map),
              "walking_direction_world": [float(v) for v in view.walking], "detector": args.detector}
    info = detected(seq, args)[2]
    if info is not None:
        result["detector_profile"] = info
    result.update(evaluate(interp, seq.joints3d))
    extra, arrays = continuous_outputs(args, interp)
    result.update(extra)
    astar_exact_difference(result)
    result["segment_lengths_m"] = seq.body.as_dict()
    result["segment_length_spread_mm"] = {k: round(1000 * v, 3) for k, v in segment_length_spread(bvh.joints).items()}
    result.update(observed_report(interp))
    run_.stamp(result, interp.timings)
    if export is not None:
        result["export_openpose"] = str(export)
        result["reconstruct_command"] = reconstruct_command(str(export), seq.fps, args, settings.refine.noise_floor,
                                                           measured_foot_lengths(seq), settings.refine.girdles)

    title = f"{os.path.basename(args.bvh)}, view {seq.view}, {obs.frames} frames at {seq.fps:g} fps, noise {seq.noise_px:g} px"
    if info is not None:
        title += f", detector {args.detector}"
    buf = io.BytesIO()
    np.savez(buf, truth=seq.joints3d, recovered=interp.best, path=interp.path, labels=interp.labels, **arrays)
    files = {
        "joints3d.npz": buf.getvalue(),
        "per_joint_errors.md": per_joint_markdown(result["per_joint_error_mm"], f"Per-joint position error, {title}"),
        "stick_figures.png": stick_figure_png(seq.joints3d, interp.best, title),
    }
    if export is not None:
        make_dir(export / "keypoints")
        write_files(export, export_files(seq, obs))
    limbs = ", ".join(f"{k} {v:.2f}" for k, v in result["limb_label_accuracy"].items())
    text = summary_lines(result) + [f"limb label accuracy: {limbs}",
                                    f"wrote {run_.out}/result.json, per_joint_errors.md, stick_figures.png, joints3d.npz"]
    if export is not None:
        text.append(f"wrote OpenPose JSON to {export}; reconstruct with:\n  {result['reconstruct_command']}")
    return run_.finish(result, files, text)
