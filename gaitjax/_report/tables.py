"""Tables a person reads: per-joint position errors in the layout of the paper's Table II."""

from __future__ import annotations

from .._model.body import JOINTS

#: Joint name -> the words the tables use.
JOINT_NAMES = {
    "NCK": "Neck", "RSH": "Right shoulder", "LSH": "Left shoulder", "REB": "Right elbow",
    "LEB": "Left elbow", "RWR": "Right wrist", "LWR": "Left wrist", "PEL": "Pelvis",
    "RHP": "Right hip", "LHP": "Left hip", "RKN": "Right knee", "LKN": "Left knee",
    "RAK": "Right ankle", "LAK": "Left ankle",
}


def per_joint_markdown(table: dict, title: str) -> str:
    """The paper's Table II layout: mean and variance of each joint's position error (mm)."""
    lines = [f"# {title}", "", "| Joint | Mean (mm) | Variance (mm²) |", "|---|---:|---:|"]
    for name in JOINTS:
        row = table[name]
        lines.append(f"| {JOINT_NAMES[name]} ({name}) | {row['mean']:.2f} | {row['var']:.2f} |")
    return "\n".join(lines) + "\n"
