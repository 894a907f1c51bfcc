"""Results a person can look at: stick-figure plots and error tables; atomic file output."""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

import numpy as np

from .._model.body import JOINTS, SEGMENTS

_NAMES = {
    "NCK": "Neck", "RSH": "Right shoulder", "LSH": "Left shoulder", "REB": "Right elbow",
    "LEB": "Left elbow", "RWR": "Right wrist", "LWR": "Left wrist", "PEL": "Pelvis",
    "RHP": "Right hip", "LHP": "Left hip", "RKN": "Right knee", "LKN": "Left knee",
    "RAK": "Right ankle", "LAK": "Left ankle",
}


def write_atomic(path: Path, data: bytes | str) -> None:
    """Write a file so that it either appears whole or not at all."""
    path = Path(path)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_json(path: Path, obj) -> None:
    write_atomic(path, json.dumps(obj, indent=2) + "\n")


def per_joint_markdown(table: dict, title: str) -> str:
    """The paper's Table II layout: mean and variance of each joint's position error (mm)."""
    lines = [f"# {title}", "", "| Joint | Mean (mm) | Variance (mm²) |", "|---|---:|---:|"]
    for name in JOINTS:
        row = table[name]
        lines.append(f"| {_NAMES[name]} ({name}) | {row['mean']:.2f} | {row['var']:.2f} |")
    return "\n".join(lines) + "\n"


def _sticks(ax, joints: np.ndarray, color: str, label: str | None = None, lw: float = 1.2):
    """Stick figures of ``joints [frames, 14, 3]`` in the camera's z-y plane (y up on screen)."""
    for f in range(joints.shape[0]):
        for s, (a, b) in enumerate(SEGMENTS[:13]):
            ax.plot(joints[f, [a, b], 2], -joints[f, [a, b], 1], color=color, lw=lw,
                    label=label if (f == 0 and s == 0) else None)


def panels_png(panels, title: str, dpi: int = 100) -> bytes:
    """Stick-figure panels on the camera's z-y plane, as PNG.

    ``panels``: ``[(name, layers)]`` where ``layers`` is a list of ``(joints [N, 14, 3], colour,
    label or None, line width)`` drawn on top of each other; a labelled panel gets a legend.
    A bare ``(name, joints, colour)`` is one layer.
    """
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = [(p[0], [(p[1], p[2], None, 1.2)]) if len(p) == 3 else p for p in panels]
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.5), sharex=True, sharey=True, squeeze=False)
    try:
        for ax, (name, layers) in zip(axes[0], panels):
            for joints, color, label, lw in layers:
                _sticks(ax, joints, color, label, lw=lw)
            if any(layer[2] for layer in layers):
                ax.legend(loc="upper right", fontsize=8)
            ax.set_title(name)
            ax.set_xlabel("z (m, optical axis)")
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel("-y (m, up)")
        fig.suptitle(title)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=dpi)
        return buf.getvalue()
    finally:
        plt.close(fig)


def stick_figure_png(truth: np.ndarray | None, recovered: np.ndarray, title: str) -> bytes:
    """The paper's Figs. 5-7: true and recovered sequences on the camera's z-y plane, as PNG."""
    panels = [("recovered", recovered, "tab:red")]
    if truth is not None:
        overlay = [(truth, "tab:blue", "true", 2.0), (recovered, "tab:red", "recovered", 0.8)]
        panels = [("true", truth, "tab:blue")] + panels + [("overlay", overlay)]
    return panels_png(panels, title, dpi=110)


def write_outputs(out: Path, files: dict[str, bytes | str]) -> None:
    """Write every file of a result, each atomically, only after all were produced in memory."""
    for name, data in files.items():
        write_atomic(Path(out) / name, data)
