"""``plot_sticks``: what it draws is the postures' segments, frame by frame, as given."""

import numpy as np

from gaitjax import SEGMENTS, plot_sticks
from gaitjax._report.figures import pyplot, zy_plane


def test_plot_sticks_draws_every_nth_frames_segments_with_a_fade():
    """One collection holds the 13 tree segments of frames 0, every, 2*every, ... in the camera's
    z-y plane (end points exactly the joints'), earlier frames lighter from alpha 0.35 to 1, and
    the label reaches the legend."""
    rng = np.random.default_rng(0)
    joints = rng.normal(size=(7, 14, 3)) + np.array([0.0, 0.0, 5.0])
    plt = pyplot()
    fig, ax = plt.subplots()
    try:
        plot_sticks(ax, joints, "tab:red", label="recovered", every=3, fade=True)
        (coll,) = ax.collections
        segs = np.asarray(coll.get_segments())                                   # [frames * 13, 2, 2]
        want = zy_plane(joints)[[0, 3, 6]][:, np.asarray(SEGMENTS[:13])].reshape(-1, 2, 2)
        np.testing.assert_array_equal(segs, want)
        alpha = coll.get_colors()[:, 3].reshape(3, 13)
        np.testing.assert_allclose(alpha, np.repeat([[0.35], [0.675], [1.0]], 13, 1))
        assert [t.get_text() for t in ax.legend().get_texts()] == ["recovered"]
        x0, x1 = ax.get_xlim()
        assert x0 <= want[..., 0].min() and want[..., 0].max() <= x1            # autoscaled to the sticks
    finally:
        plt.close(fig)


def test_the_figures_fixed_margins_keep_every_label_and_title_inside_the_figure(monkeypatch):
    """The figures set fixed margins (``margins``) rather than measuring their text with
    ``tight_layout``: every axes' ticks, labels and title, and the suptitle, must still lie
    inside the figure, and no two axes may overlap, on real and on wide-ranging data."""
    from gaitjax import synthetic_walk
    from gaitjax._report import figures, reconstruction

    checked = []

    def check(fig, dpi):
        renderer = fig.canvas.get_renderer()
        box = fig.bbox
        boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
        for ax, b in zip(fig.axes, boxes):
            assert b.x0 >= box.x0 - 1 and b.y0 >= box.y0 - 1 and b.x1 <= box.x1 + 1 and b.y1 <= box.y1 + 1, \
                (ax.get_title(), b, box)
        for i in range(len(boxes)):
            for j in range(i + 1, len(boxes)):
                assert not boxes[i].overlaps(boxes[j]), (i, j)
        title = fig._suptitle.get_window_extent(renderer)
        assert title.y1 <= box.y1 + 1 and all(not title.overlaps(b) for b in boxes)
        checked.append(len(fig.axes))
        return b"png"

    monkeypatch.setattr(figures, "png", check)
    monkeypatch.setattr(reconstruction, "png", check)
    seq = synthetic_walk("front-right", frames=20)
    far = seq.joints3d * 40.0 - 100.0                 # long tick labels (-100 .. -40 m)
    for x in (seq.joints3d, far):
        reconstruction.reconstruction_png(x, "a title as long as a run's: 60 frames, front-right, 2 px")
        reconstruction.angles_png(x, 30.0, "sagittal angles", truth=x)
        figures.stick_figure_png(x, x, "true and recovered")
        figures.stick_figure_png(None, x, "recovered only")
    assert checked == [2, 2, 3, 1] * 2
