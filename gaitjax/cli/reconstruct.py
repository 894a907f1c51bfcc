"""``gaitjax reconstruct``: 3-D gait from real 2-D keypoints (OpenPose BODY_25 or BODY_25B, COCO-17 from MMPose
or COCO results, MediaPipe Pose), through a pinhole camera with OpenCV distortion."""

from __future__ import annotations

import argparse
import dataclasses
import io
import os
import time

import numpy as np

from .._data.camera_file import read_camera_file
from .._data.formats import FORMATS, detect, read_keypoints
from .._data.people import MIN_SEGMENT_FRAMES
from .._data.model_json import read_head_model, read_segments
from .._errors import InputError
from .._export.outputs import gait_outputs
from .._feet.feet import reconstruct_feet
from .._feet.postures import ANKLE_RANGE_DEG
from .._model.distortion import undistort_pixels
from .._perception.lengths import HEIGHT_RANGE, estimate_lengths, head_depths, scale_head
from .._model.body import FOOT_POINTS, HEAD_POINTS, JOINTS, LABEL_CHARS, LABELLED_JOINTS, HeadModel
from .._model.frames import sagittal_angles
from .._model.joint_limits import limit_report
from .._passes import first_pass_frames
from .._perception.tracks import track_sigma
from .._pipeline import FirstAnswer, Observations, _tracks, track_noise
from .._report.reconstruction import angles_png, reconstruction_png
from ._common import (Run, add_output_flags, float_where, int_at_least, knowledge_lines, log, nonneg_float,
                      observed_report, positive_float)
from ._continuous import add_continuous_flags, continuous_outputs
from ._floor import floor_from, floor_report
from ._segments import combine, combine_continuous, padded
from ._options import INTERPRET, REFINE, ROOT, add_flags, settings_from

#: The settings this command's flags set.
FLAGS = INTERPRET + ROOT + REFINE


def add_parser(sub) -> None:
    p = sub.add_parser(
        "reconstruct",
        help="recover 3-D gait from 2-D keypoints (OpenPose, MMPose/COCO-17, MediaPipe)",
        description="Read 2-D keypoints (a folder of OpenPose BODY_25 or BODY_25B files, MMPose/RTMPose predictions, "
        "a COCO keypoint results file or MediaPipe Pose landmarks; --format auto tells which), choose and "
        "track the walker, undistort the points with the camera's OpenCV distortion, and recover the 3-D "
        "joints (camera frame, metres) for the person's segment lengths. Writes joints3d.csv, joints3d.npz, "
        "result.json, reconstruction.png and angles.png under --out (and joints3d_floor.csv with --camera-height), "
        "and the gait analysis in the walker's lab frame (report.html, gait.csv, angles.mot, joints.trc, joints.bvh, "
        "joints.c3d with ezc3d; --no-gait skips it), "
        "only after everything is computed; frames outside the reconstructed segments (the walker away for longer "
        "than --max-gap) are NaN.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter,
    )
    p.add_argument("keypoints", metavar="PATH", help="keypoints: a folder (OpenPose, MMPose per image) or a file "
                   "(MMPose, COCO results, MediaPipe)")
    p.add_argument("--format", default="auto", choices=("auto",) + FORMATS,
                   help="keypoint format (openpose: BODY_25, body25b: OpenPose's BODY_25B layout); auto detects it "
                   "from the JSON's structure (BODY_25 from BODY_25B by the keypoints' geometry) and says what it "
                   "found")
    p.add_argument("--person", default="largest", type=_person,
                   help="which person is the walker: a person/track id from the files (no tracking), or, "
                   "after tracking everybody over all frames, 'largest' (the track with the largest sum of "
                   "box diagonals over its frames: presence and size) or 'centre' (the track closest to "
                   "the image centre in the median, among those covering at least half as many frames as "
                   "the longest)")
    p.add_argument("--image-size", nargs=2, type=positive_float, default=None, metavar=("WIDTH", "HEIGHT"),
                   help="image size (px) for MediaPipe landmarks normalised to [0, 1]")
    p.add_argument("--camera", required=True, metavar="FILE",
                   help='intrinsics: {"fx", "fy", "cx", "cy"} (px) JSON, or OpenCV camera_matrix + dist_coeffs '
                   "(k1 k2 p1 p2 k3) as JSON or YAML (cv2.FileStorage's too); the points are undistorted first. "
                   "Or a calibration of several cameras with their poses (Pose2Sim's / Anipose's .toml, world z up, "
                   "floor z = 0): its extrinsics also give the floor, as --floor-normal and --camera-height would "
                   "(those flags replace them)")
    p.add_argument("--camera-name", metavar="NAME", default=None,
                   help="the camera of a calibration .toml of several cameras: its name or table key (cam02 "
                   "matches [cam_02])")
    p.add_argument("--fps", type=positive_float, required=True, help="frame rate of the sequence")
    floor = p.add_mutually_exclusive_group()
    floor.add_argument("--pitch", type=float_where(lambda v: abs(v) < 80, "degrees in (-80, 80)"), default=None,
                       metavar="DEG", help="the camera looks this far below the horizontal, without roll: up is "
                       "known (else estimated from the walk)")
    floor.add_argument("--floor-normal", nargs=3, type=float, default=None, metavar=("NX", "NY", "NZ"),
                       help="the floor's normal in the camera frame (x right, y down, z forward), pointing up; "
                       "for a rolled camera, instead of --pitch")
    p.add_argument("--camera-height", type=positive_float, default=None, metavar="M",
                   help="camera centre's height above the floor (m; needs --pitch, --floor-normal or a calibration "
                   ".toml): adds "
                   "joints3d_floor.csv (floor frame: y up, heights above the floor) and the ankles' height "
                   "above the floor to result.json, a check of the scale")
    body = p.add_mutually_exclusive_group(required=True)
    body.add_argument("--segments", metavar="FILE.json", default=None,
                      help='segment lengths {"A-B": metres} for all 17 segments (e.g. "NCK-RSH")')
    body.add_argument("--height", type=positive_float, default=None,
                      help="person's height (m, 0.5-2.5) instead of --segments: the lengths are estimated from the "
                      "sequence (reach bound, symmetry, the girdles seen, proportions), then again over the depths "
                      "of a first reconstruction, so the pipeline runs twice; result.json reports them")
    p.add_argument("--head-model", metavar="FILE.json", default=None,
                   help=f"head points {{name: [x, y, z]}} (m, any head-fixed frame) for {', '.join(HEAD_POINTS)}; "
                   "default: a standard head, scaled to agree with the segment lengths and left out of the "
                   "refinement (its size is a guess; result.json: head_scale)")
    p.add_argument("--min-confidence", type=nonneg_float, default=0.1,
                   help="keypoints below this confidence count as missing; the others are weighted by their "
                   "confidence")
    p.add_argument("--max-gap", type=int_at_least(0), default=10,
                   help="longest absence (frames) of the whole walker that the fit bridges; the walker away for "
                   "longer splits the sequence into segments reconstructed separately (NaN between; segments under "
                   f"{MIN_SEGMENT_FRAMES} frames are reported, not reconstructed). A single keypoint missing is "
                   "bridged however long (result.json: 'inferred'; the CSV's 'inferred' column), unless it is a "
                   "joint missing in every frame")
    feet = p.add_mutually_exclusive_group()
    feet.add_argument("--feet", dest="feet", action="store_const", const="on", default="auto",
                      help="require the feet: each foot's heel and big toe (BODY_25, BODY_25B, MediaPipe) placed in "
                      "3-D from their pixels and the reconstructed ankle (two depths each, walking knowledge, the "
                      "smoothest sequence, then a rigid foot fitted to the pixels; the joints do not change). "
                      "Without --feet or --no-feet: the feet wherever the keypoints have them. With --feet, an input "
                      "without any foot point is an error")
    feet.add_argument("--no-feet", dest="feet", action="store_const", const="off", default=argparse.SUPPRESS,
                      help="leave the feet out even where the keypoints have them (the ankle angle is then absent)")
    p.add_argument("--foot-lengths", nargs=3, type=positive_float, default=None, metavar=("AK_HE", "AK_TO", "HE_TO"),
                   help="the feet's lengths (m): ankle to heel, ankle to big toe, heel to big toe, the same for both "
                   "feet, as the detector's points lie. Default: each the larger of a prior (a share of thigh + shank "
                   "measured on a real BODY_25B trial) and what the images show of it (result.json: feet)")
    p.add_argument("--events-from", choices=("ankles", "heels"), default="ankles",
                   help="what the gait events, the floor and the step lengths are read from where there are feet: "
                   "the ankles (default: reconstructed feet are noisier than the ankles they hang from; on motion "
                   "capture at 2 px heel events put step lengths and cadence twice as far off) or the heels and toes")
    p.add_argument("--no-gait", action="store_true",
                   help="skip the gait analysis: no report.html, gait.csv, angles.mot, joints.trc, joints.bvh, joints.c3d")
    add_flags(p, "reconstruct", ROOT)
    add_flags(p, "reconstruct", INTERPRET)
    add_output_flags(p, "gaitjax-recon")
    add_continuous_flags(p, "reconstruct")
    p.set_defaults(func=run)


def _person(text: str):
    """``--person``: an integer id or a rule name."""
    try:
        return int(text)
    except ValueError:
        return text


def joints_csv(joints3d: np.ndarray, inferred: np.ndarray | None = None) -> str:
    """``frame,joint,x,y,z,inferred`` rows (metres, camera frame), 14 per frame in ``JOINTS``
    order; numbers written to round-trip exactly; ``inferred`` 1 where the joint was not observed
    (``inferred [frames, 14]``, default none), 0 elsewhere.  A reader by column name reads the
    first five columns as before."""
    lines = ["frame,joint,x,y,z,inferred"]
    for f in range(joints3d.shape[0]):
        for j, name in enumerate(JOINTS):
            x, y, z = (float(v) for v in joints3d[f, j])
            flag = int(inferred is not None and bool(inferred[f, j]))
            lines.append(f"{f},{name},{x!r},{y!r},{z!r},{flag}")
    return "\n".join(lines) + "\n"


def label_strings(labels: np.ndarray) -> list[str]:
    """One string of 13 characters F / R / D per frame, joints in ``LABELLED_JOINTS`` order."""
    return ["".join(LABEL_CHARS[int(v)] for v in row) for row in labels]


def _inputs(args):
    """The camera and its distortion, the body, the head model and the keypoints (undistorted)
    the options name."""
    if args.height is not None and not HEIGHT_RANGE[0] <= args.height <= HEIGHT_RANGE[1]:
        raise InputError(f"--height {args.height:g}: a person's height in metres, between {HEIGHT_RANGE[0]} and "
                         f"{HEIGHT_RANGE[1]}")
    camera, distortion = read_camera_file(args.camera, args.camera_name)
    if args.head_model is not None:
        head = read_head_model(args.head_model)
    else:
        head = HeadModel.default(args.height) if args.height is not None else HeadModel.default()
    fmt = detect(args.keypoints) if args.format == "auto" else args.format
    if args.format == "auto":
        log(f"{args.keypoints}: {fmt} keypoints (--format auto)", args.quiet or args.json)
    kp = read_keypoints(args.keypoints, fmt, args.min_confidence, args.max_gap, args.person,
                        (camera.cx, camera.cy), args.image_size)
    if args.feet == "on" and (kp.feet2d is None or not np.isfinite(kp.feet2d).any()):
        raise InputError(f"--feet: {args.keypoints} has no foot points (" + (
            f"{fmt} keypoints have none: BODY_25, BODY_25B and MediaPipe do" if kp.feet2d is None else
            f"every heel and big toe is missing or under --min-confidence {args.min_confidence:g}") + ")")
    if args.feet == "off":
        kp = dataclasses.replace(kp, feet2d=None, feet_confidence=None)
    if not distortion.is_zero:
        kp = dataclasses.replace(kp, joints2d=undistort_pixels(kp.joints2d, camera, distortion),
                                 head2d=undistort_pixels(kp.head2d, camera, distortion),
                                 feet2d=None if kp.feet2d is None else undistort_pixels(kp.feet2d, camera, distortion))
    body = read_segments(args.segments) if args.segments is not None else \
        estimate_lengths(_seen(kp.joints2d, kp), camera, args.height)
    quiet = args.quiet or args.json
    n = kp.joints2d.shape[0]
    for (a, b), (c, d) in zip([(0, 0)] + list(kp.segments), list(kp.segments) + [(n, n)]):
        if c > b:
            log(f"the walker is away from frames {b}-{c - 1} ({c - b} frames, longer than the --max-gap of "
                f"{args.max_gap}): " + ("the sequence splits there" if 0 < b and c < n else "not reconstructed"), quiet)
    for (a, b), keep in zip(kp.segments, kp.kept):
        if not keep:
            log(f"frames {a}-{b - 1}: {b - a} frame(s) with the walker, fewer than {MIN_SEGMENT_FRAMES}: "
                "not reconstructed", quiet)
    if kp.bridged:
        per: dict = {}
        for b in kp.bridged:
            per[b["joint"]] = per.get(b["joint"], 0) + b["frames"]
        log(f"{len(kp.bridged)} gap(s) filled by the fit (missing frames per point: "
            + ", ".join(f"{k} {v}" for k, v in per.items()) + "; result.json lists them under 'bridged', the "
            "joints inferred per frame under 'inferred')", quiet)
    return camera, distortion, body, head, kp


def _seen(x: np.ndarray, kp) -> np.ndarray:
    """``x [frames, ...]`` over the frames that will be reconstructed (the kept segments)."""
    return np.concatenate([x[a:b] for (a, b), keep in zip(kp.segments, kp.kept) if keep])


def _kept(kp, fps: float):
    """``(first, end, Observations)`` of each segment that is reconstructed."""
    for (a, b), keep in zip(kp.segments, kp.kept):
        if keep:
            yield a, b, Observations(kp.joints2d[a:b], kp.head2d[a:b], fps, kp.confidence[a:b],
                                     kp.head_confidence[a:b], neck_midpoint=kp.neck_midpoint)


def _result(args, obs, interp, kp, camera, distortion, body) -> dict:
    """The reconstruction's JSON (without the refinement and the timings)."""
    c = interp.summary
    angles = sagittal_angles(interp.best)
    result = {
        "input": os.fspath(args.keypoints), "format": kp.format, "person": args.person,
        "people_per_frame_max": int(kp.people), "frames": int(obs.frames), "fps": float(args.fps),
        "solver": args.solver, "rules": args.rules, "k": args.k, "merge_mm": args.merge_mm, "root": args.root,
        "cost": float(interp.cost),
        "label_joints": [JOINTS[j] for j in LABELLED_JOINTS],
        "labels": label_strings(interp.labels),
        "path": [int(x) for x in interp.path],
        "candidates_per_frame": [int(x) for x in c.counts],
        "tree_postures_per_frame": [int(x) for x in c.tree_counts],
        "filter_report": {k: [int(x) for x in v] for k, v in c.report.items()},
        "bridged": kp.bridged,
        "pixel_sigma_px": float(interp.pixel_sigma),
        "refined": interp.refined is not None,
        **observed_report(interp),
        "camera": camera.as_dict(),
        "distortion": distortion.as_dict(),
        "segment_lengths_m": body.as_dict(),
        "segment_lengths_from": "--segments" if args.segments is not None else
        f"estimated from the sequence for --height {args.height:g}",
        "sagittal_angles_deg": {k: [round(float(v), 3) for v in a] for k, a in angles.items()},
    }
    if interp.exact is not None:
        result["exact_cost"] = float(interp.exact[0])
    if interp.astar is not None:
        result["astar"] = {"cost": float(interp.astar.cost), "nodes_expanded": int(interp.astar.nodes_expanded)}
    return result


def _lengths_second_pass(run_, args, kp, body, camera, head, settings, floor):
    """``(body, seconds, answers)``: the lengths from ``--height`` again, with the depths of a first
    reconstruction (the whole pipeline) under the first estimate, which undo the perspective of
    limbs nearer the camera than the torso (``estimate_lengths``'s ``depth``).  Not the discrete
    path's depths: at 2 px they are off by 70 mm, root-relative, and made the lengths worse, so
    the first pass refines even under ``--no-refine``.  With ``--traits walker`` that pass is
    the population's, and its answers (one per segment) are the walker's first pass too."""
    t0 = time.perf_counter()
    first = dataclasses.replace(settings, refine=dataclasses.replace(settings.refine, enabled=True))
    if settings.candidates.traits == "walker":   # this pass is the first of the walker's two as well
        first = dataclasses.replace(first, candidates=dataclasses.replace(settings.candidates, traits="population"))
    answers, seen = [], []
    for _, _, obs in _kept(kp, args.fps):
        # the middle seconds of each segment (``first_pass_frames``), at the noise of all its frames
        idx, stride = first_pass_frames(obs.frames, obs.fps, settings.candidates.first_pass_s)
        sigma = track_noise(obs, settings.refine)[0]
        here = dataclasses.replace(first, refine=dataclasses.replace(first.refine, pixel_sigma=sigma))
        x = run_.interpret(obs.take(idx, stride), body, camera, head, here,
                           up=None if floor is None else floor.up).fitted
        answers.append(FirstAnswer(x, idx, stride))
        seen.append(obs.joints2d[idx])
    uv = _seen(kp.joints2d, kp)
    body = estimate_lengths(np.concatenate(seen), camera, args.height, pixel_sigma=track_sigma(uv, np.isfinite(uv).all(-1)),
                            depth=np.concatenate([a.joints3d[..., 2] for a in answers]))
    return body, time.perf_counter() - t0, answers


def _head_depths(args, kp, camera, head, settings):
    """Without ``--head-model``: ``head_depths`` of the standard head, from which it is scaled to
    agree with the lengths, given or estimated (``scale_head``; ``head_for_lengths``): the
    standard head is a 1.75 m adult's, and on a synthetic walker of 1.55 m given its lengths,
    noise-free, it put the result 70.6 mm off where the scaled one gave 1.2 mm.  The head points
    are those the pipeline's head pose sees: gaps and outliers filled per segment
    (``_pipeline._tracks``), so that a detector missing an ear in every other frame still scales
    it.  None with a head model given (kept as it is)."""
    if args.head_model is not None:
        return None
    heads = [_tracks(obs, settings.refine)[2] for _, _, obs in _kept(kp, args.fps)]
    return head_depths(head, _seen(kp.joints2d, kp), np.concatenate(heads), camera, kp.neck_midpoint)


def girdle_lines(refine: dict) -> list[str]:
    """The summary's line on the girdles the refinement fitted (``RefineSettings.girdles``): the
    points' widths against the given ones, the first segment's where there are several."""
    lengths = refine.get("lengths")
    first = lengths[0] if isinstance(lengths, list) else lengths
    if not first or not first.get("girdles_only"):
        return []
    c = first["length_change_mm"]
    more = f" (segment 1 of {len(lengths)})" if isinstance(lengths, list) else ""
    return [f"girdles of the 2-D points{more}: shoulder width {c['shoulder width']:+.0f} mm, hip width "
            f"{c['hip width']:+.0f} mm against the given lengths"
            + (f", at the bound: {', '.join(first['at_bound'])}" if first["at_bound"] else "")
            + "; the joints are given at the given widths (result.json: refine.lengths)"]


def _head_text(result: dict) -> str:
    """The summary's words on the head pose and the root's sources."""
    rms = result["head_pose_rms_px"]
    head = "head never seen" if rms is None else f"head-pose rms {rms:.2f} px"
    sources = result["root_sources"]
    if set(sources) <= {"head"}:
        return head
    return head + "; root from " + ", ".join(f"{k} in {v}" for k, v in sources.items()) + " frame(s)"


def run(args) -> int:
    run_ = Run(args, "gaitjax-recon")
    # without a head model the standard head, scaled to agree with the lengths (scale_head), is
    # a prior, and its size sets the depth its points pull the neck to: left out of the fit.  A
    # head 6.7 % off (CMU, 2 px, --height) put the root 169 mm off in the fit, 120 mm out of it;
    # the synthetic walker of 1.55 m with its lengths, noise-free: 6.5 mm in, 1.2 mm out
    head_fit = {} if args.head_model is not None else {"refine": {"head": False}}
    settings = settings_from(args, "reconstruct", FLAGS, **head_fit)
    floor = floor_from(args)
    camera, distortion, body, head, kp = _inputs(args)
    n = kp.joints2d.shape[0]
    done, results, continuous = [], [], []
    first_pass_s, standard = 0.0, head
    depths = _head_depths(args, kp, camera, standard, settings)
    head, head_scale = scale_head(standard, body, depths)
    answers = None
    if args.segments is None:
        body, first_pass_s, answers = _lengths_second_pass(run_, args, kp, body, camera, head, settings, floor)
        head, head_scale = scale_head(standard, body, depths)
    for k, (a, b, obs) in enumerate(_kept(kp, args.fps)):
        interp = run_.interpret(obs, body, camera, head, settings, up=None if floor is None else floor.up,
                                keep_graph=args.soft is not None,
                                first_answer=None if answers is None else answers[k])
        extra, arrays = continuous_outputs(args, interp)
        done.append((a, b, interp))
        results.append((a, b, _result(args, obs, interp, kp, camera, distortion, body)))
        continuous.append((a, b, extra, arrays))
    result = combine(results, n)
    result["head_model"] = args.head_model if args.head_model is not None else \
        "standard, scaled " + (f"to --height {args.height:g} and " if args.segments is None else "") + \
        f"by {head_scale:.4f} to agree with the " + ("segment lengths" if args.segments else "estimated lengths")
    result["head_scale"] = head_scale
    result["head_in_refinement"] = bool(settings.refine.head) and not kp.neck_midpoint   # (Observations.neck_midpoint)
    extra, arrays = combine_continuous(continuous, n)
    result.update(extra)
    costs = {(a, b): i.cost for a, b, i in done}
    result["segments"] = [
        {"first_frame": a, "last_frame": b - 1, "frames": b - a, "cost": float(costs[a, b]) if keep else None,
         "reconstructed": keep} | ({} if keep else {"why": f"shorter than {MIN_SEGMENT_FRAMES} frames"})
        for (a, b), keep in zip(kp.segments, kp.kept)]
    timings: dict = {}
    for _, _, i in done:
        for k, v in i.timings.items():
            timings[k] = timings.get(k, 0.0) + v
    if first_pass_s:
        timings["lengths_first_pass"] = first_pass_s
    run_.stamp(result, timings)

    best = padded(done, n, lambda i: i.best)
    inferred = padded(done, n, lambda i: i.inferred, False)
    labels, path = padded(done, n, lambda i: i.labels, -1), padded(done, n, lambda i: i.path, -1)
    feet = None
    if kp.feet2d is not None and np.isfinite(kp.feet2d).any():    # docs/design.md, "Feet"
        given = None if args.foot_lengths is None else \
            dict(zip(("ankle_heel", "ankle_toe", "heel_toe"), args.foot_lengths))
        feet = reconstruct_feet(best, kp.feet2d, camera, body, args.fps, kp.feet_confidence, lengths=given,
                                sigma_px=float(result.get("pixel_sigma_px") or 2.0))
        result["feet"] = feet.as_dict()
        arrays = dict(arrays, feet3d=feet.stacked, feet=np.array(FOOT_POINTS))
    if floor is not None:
        result["floor"] = floor_report(floor, best, args.quiet or args.json)
    result["joint_limits"] = limit_report(best)          # the answer's frames outside the ranges of motion
    cost = result["cost"]
    split = "" if len(kp.segments) == 1 and kp.segments[0] == (0, n) else \
        f", {len(done)} segment(s) of {sum(b - a for a, b, _ in done)} reconstructed"
    title = f"{os.path.basename(os.path.normpath(args.keypoints))}: {n} frames at {args.fps:g} fps{split}"
    buf = io.BytesIO()
    np.savez(buf, joints3d=best, joints=np.array(JOINTS), labels=labels, path=path, cost=cost, fps=args.fps,
             inferred=inferred, **arrays)
    files = {
        "joints3d.csv": joints_csv(best, inferred),
        "joints3d.npz": buf.getvalue(),
        "reconstruction.png": reconstruction_png(best, title),
        "angles.png": angles_png(best, args.fps, f"Sagittal joint angles, {title}"),
    }
    if "joints3d_discrete" in arrays:
        files["joints3d_discrete.csv"] = joints_csv(arrays["joints3d_discrete"], inferred)
    if floor is not None and floor.height is not None:
        files["joints3d_floor.csv"] = joints_csv(floor.to_floor(best), inferred)
    counts = np.concatenate([i.summary.counts for _, _, i in done])
    refined = [i.refined for _, _, i in done if i.refined is not None]
    text = [f"{n} frames{split}, candidates per frame: median {int(np.median(counts))}, max {int(counts.max())}",
            f"cost {cost:.4f} ({args.solver}); " + _head_text(result)
            + f"; {len(kp.bridged)} gap(s) filled; pixel noise {result['pixel_sigma_px']:.2f} px"]
    if refined:
        r = result["refine"]
        text.append(f"refined: reprojection rms {r['reprojection_rms_px']:.2f} px, {r['iterations']} steps, "
                    f"{len(r['unreliable_frames'])} unreliable frame(s)"
                    + (f" {r['unreliable_frames']}" if r["unreliable_frames"] else ""))
        text += girdle_lines(r)
    lim = result["joint_limits"]
    if lim["frames"]:
        text.append(f"outside the joints' ranges of motion in {lim['frames']} frame(s), up to {lim['worst_deg']:.0f} "
                    "degrees: " + ", ".join(f"{k} {v}" for k, v in lim["by_angle"].items()))
    text += knowledge_lines(result.get("refine") or {})
    if feet is not None:
        f = result["feet"]
        text.append("feet: heel and big toe in " + ", ".join(f"{k} {v}" for k, v in f["frames"].items())
                    + f" frame(s); lengths ({f['lengths_from']}) ankle-heel {f['lengths_m']['ankle_heel']:.3f}, "
                    f"ankle-toe {f['lengths_m']['ankle_toe']:.3f}, heel-toe {f['lengths_m']['heel_toe']:.3f} m "
                    "(joints3d.npz: feet3d)")
        out = {k: len(v) for k, v in f["ankle_outside_range_frames"].items() if v}
        if out:
            lo, hi = ANKLE_RANGE_DEG
            text.append(f"ankle angle outside {lo:g}..{hi:g} degrees in " + ", ".join(
                f"{n} frame(s) of the {'right' if k == 'R' else 'left'} foot" for k, n in out.items())
                + " (result.json: feet.ankle_outside_range_frames)")
    text.append(f"wrote {run_.out}/joints3d.csv (the {'refined' if refined else 'discrete'} answer), "
                "joints3d.npz, result.json, reconstruction.png, angles.png"
                + (", joints3d_discrete.csv" if "joints3d_discrete" in arrays else "")
                + (", joints3d_floor.csv (floor frame)" if "joints3d_floor.csv" in files else ""))
    if not args.no_gait:      # the gait analysis, its exports and report.html (docs/design.md, "Gait analysis")
        result["gait"], gait_files, gait_text = gait_outputs(best, args.fps, floor, title, points2d=kp.joints2d,
                                                               feet=None if feet is None else feet.points,
                                                               feet_in_events=args.events_from == "heels")
        files.update(gait_files)
        text += gait_text
    return run_.finish(result, files, text)
