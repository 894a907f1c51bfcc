"""Every gait output of a reconstruction, from one call: ``gait_outputs``.

Files (all in the lab frame of ``_gait/frame.py`` over the analysed frames; docs/design.md, "Gait
analysis"): ``report.html``, ``gait.csv`` (one row per step), ``angles.mot``, ``joints.trc``,
``joints.bvh`` and, where ezc3d is installed (``pip install gaitjax[export]``), ``joints.c3d``.
Where the analysis cannot be made (a walk too short for one gait cycle, no walking direction, a
floor that cannot be estimated) only ``report.html`` is written, saying why, and ``result.json``'s
``gait`` holds ``error``: the reconstruction itself stands.
"""

from __future__ import annotations

import numpy as np

from .._errors import InputError
from .._gait.analysis import Gait, analyse_gait
from .._gait.angles import leg_swaps
from .._gait.parameters import gait_csv
from .._model.floor import Floor
from . import c3d
from .bvh_out import bvh_text
from .html import report_html
from .mot import mot_text
from .trc import joints_trc


def gait_files(gait: Gait, title: str) -> dict[str, str | bytes]:
    """The files of a gait analysis (the module docstring); times from the input's frame 0."""
    fps = gait.fps
    files = {"report.html": report_html(title, fps, gait), "gait.csv": gait_csv(gait.steps),
             "angles.mot": mot_text(gait.angles, fps, start_s=gait.first / fps),
             "joints.trc": joints_trc(gait.joints_lab, fps, gait.feet_lab, first=gait.first),
             "joints.bvh": bvh_text(gait.joints_lab, fps)}
    data = c3d.c3d_bytes(gait.joints_lab, fps, [dict(e.as_dict(), time_s=e.time_s) for e in gait.events], gait.feet_lab)
    if data is not None:
        files["joints.c3d"] = data
    return files


def gait_outputs(joints3d: np.ndarray, fps: float, floor: Floor | None = None, title: str = "gait",
                 feet: dict | None = None, points2d: np.ndarray | None = None,
                 swaps: np.ndarray | None = None, feet_in_events: bool = False) -> tuple[dict, dict, list[str]]:
    """``(result.json's "gait", files, log lines)`` of a reconstruction ``joints3d [N, 14, 3]``
    (camera frame, m; NaN where not reconstructed) at ``fps``, with the ``floor`` where known, the
    foot points where given, and the suspected leg swaps per frame: ``swaps [N]``, or those of the
    input's 2-D points ``points2d [N, 14, 2]`` (``angles.leg_swaps``), else those of ``joints3d``;
    ``feet_in_events``: as ``analyse_gait``."""
    if swaps is None and points2d is not None:
        swaps = leg_swaps(points2d)
    try:
        gait = analyse_gait(joints3d, fps, floor, feet, swaps, feet_in_events)
    except InputError as exc:
        return ({"error": str(exc)}, {"report.html": report_html(title, fps, None, joints3d, str(exc))},
                [f"warning: no gait analysis: {exc} (report.html says so)"])
    section = gait.as_dict()
    files = gait_files(gait, title)
    s = gait.summary
    lines = [f"wrote report.html, gait.csv, angles.mot, joints.trc, joints.bvh{', joints.c3d' if 'joints.c3d' in files else ''}"
             " (lab frame: X forward, Y up, Z right)"]
    if s["cadence_steps_min"]["n"]:
        lines.insert(0, f"gait: {s['cadence_steps_min']['n']} step(s): cadence {s['cadence_steps_min']['mean']:.1f} steps/min, "
                     f"step length {s['step_length_m']['mean']:.3f} m, speed {s['speed_m_s']['mean']:.2f} m/s; "
                     f"{len(gait.events)} events, {len(gait.violations)} out of order")
    if "joints.c3d" not in files:
        lines.append("no joints.c3d: ezc3d is not installed (pip install 'gaitjax[export]')")
        section["c3d"] = "not written: ezc3d is not installed"
    return section, files, lines
