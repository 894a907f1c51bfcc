"""Stick figures: one drawing function (``plot_sticks``), the paper's panels on the camera's z-y
plane (Figs. 5-9), and PNG bytes of them."""

from __future__ import annotations

import io

import numpy as np

from .._model.body import SEGMENTS


def zy_plane(joints3d: np.ndarray) -> np.ndarray:
    """Camera-frame joints ``[..., 14, 3]`` -> the paper's view ``[..., 14, 2]``: z (the optical
    axis) to the right, -y (up) upwards."""
    return np.stack([joints3d[..., 2], -joints3d[..., 1]], axis=-1)


def plot_sticks(ax, joints: np.ndarray, color, label: str | None = None, lw: float = 1.2, every: int = 1,
                fade: bool = False) -> None:
    """Draw stick figures (the 13 tree segments) of a sequence on a matplotlib axes.

    ``joints``: ``[frames, 14, 3]`` camera-frame joints, drawn in the camera's z-y plane as the
    paper's figures (``zy_plane``), or ``[frames, 14, 2]`` points drawn as given.  Every
    ``every``-th frame; ``fade`` draws earlier frames lighter; ``label`` names the first line.
    """
    from matplotlib.collections import LineCollection
    from matplotlib.colors import to_rgba

    xy = zy_plane(joints) if joints.shape[-1] == 3 else joints
    frames = np.arange(0, xy.shape[0], every)
    seg = np.asarray(SEGMENTS[:13])
    lines = xy[frames][:, seg]                                   # [frames, 13, 2 ends, 2]
    rgba = np.tile(to_rgba(color), (len(frames), 1))
    if fade:
        rgba[:, 3] = 0.35 + 0.65 * np.arange(len(frames)) / max(len(frames) - 1, 1)
    # One collection, not a line per segment and frame: ~300 artists made the figures most of a
    # short run's writing time.
    ax.add_collection(LineCollection(lines.reshape(-1, 2, 2), colors=np.repeat(rgba, len(seg), 0),
                                     linewidths=lw, label=label))
    ax.autoscale_view()


def pyplot():
    """matplotlib's pyplot on the Agg backend (files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def margins(fig, left: float = 0.8, right: float = 0.25, bottom: float = 0.6, top: float = 0.75,
            wspace: float = 0.25, hspace: float = 0.2) -> None:
    """Fixed margins (inches) round the axes, ``wspace``/``hspace`` as ``subplots_adjust``'s, in
    place of ``tight_layout``, which draws the figure once more to measure its text (about half
    of a figure's time).  The defaults leave room for the tick labels, axis labels, titles and
    suptitle of this package's figures."""
    w, h = fig.get_size_inches()
    fig.subplots_adjust(left=left / w, right=1.0 - right / w, bottom=bottom / h, top=1.0 - top / h,
                        wspace=wspace, hspace=hspace)


def png(fig, dpi: int) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return buf.getvalue()


def panels_png(panels, title: str, dpi: int = 100) -> bytes:
    """Stick-figure panels on the camera's z-y plane, as PNG.

    ``panels``: ``[(name, layers)]`` where ``layers`` is a list of ``(joints [N, 14, 3], colour,
    label or None, line width)`` drawn on top of each other; a labelled panel gets a legend.
    A bare ``(name, joints, colour)`` is one layer.
    """
    plt = pyplot()
    panels = [(p[0], [(p[1], p[2], None, 1.2)]) if len(p) == 3 else p for p in panels]
    fig, axes = plt.subplots(1, len(panels), figsize=(5 * len(panels), 4.5), sharex=True, sharey=True, squeeze=False)
    try:
        for ax, (name, layers) in zip(axes[0], panels):
            for joints, color, label, lw in layers:
                plot_sticks(ax, joints, color, label, lw=lw)
            if any(layer[2] for layer in layers):
                ax.legend(loc="upper right", fontsize=8)
            ax.set_title(name)
            ax.set_xlabel("z (m, optical axis)")
            ax.set_aspect("equal", adjustable="box")
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel("-y (m, up)")
        fig.suptitle(title)
        margins(fig, wspace=0.12)
        return png(fig, dpi)
    finally:
        plt.close(fig)


def stick_figure_png(truth: np.ndarray | None, recovered: np.ndarray, title: str) -> bytes:
    """The paper's Figs. 5-7: true and recovered sequences on the camera's z-y plane, as PNG."""
    panels = [("recovered", recovered, "tab:red")]
    if truth is not None:
        overlay = [(truth, "tab:blue", "true", 2.0), (recovered, "tab:red", "recovered", 0.8)]
        panels = [("true", truth, "tab:blue")] + panels + [("overlay", overlay)]
    return panels_png(panels, title, dpi=110)
