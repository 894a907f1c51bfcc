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
