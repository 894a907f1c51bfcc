"""Hostile input and hostile output folders: one clear line, exit 2 / InputError, nothing partial."""

import os
import stat

import pytest

from gaitjax import InputError
from gaitjax._report.output import write_outputs
from test_bvh import CLEAN as BVH      # the two-frame file the BVH tests start from


@pytest.mark.parametrize("umask", [0o022, 0o002, 0o077])
def test_output_files_get_the_users_umask(tmp_path, umask):
    """mkstemp creates 0600; the published files must have 0666 & ~umask like any other tool's."""
    old = os.umask(umask)
    try:
        write_outputs(tmp_path, {"a.json": "{}\n", "b.npz": b"\0\1"})
    finally:
        os.umask(old)
    for name in ("a.json", "b.npz"):
        assert stat.S_IMODE((tmp_path / name).stat().st_mode) == 0o666 & ~umask
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.json", "b.npz"]


def test_disk_full_mid_write_leaves_the_earlier_result(tmp_path, monkeypatch):
    """ENOSPC on the second file: no temporary file is left and the first file's earlier
    version is untouched (nothing is renamed until every file was written)."""
    import errno

    write_outputs(tmp_path, {"a.txt": "old a", "b.txt": "old b"})
    real_fdopen = os.fdopen
    calls = []

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def fdopen(fd, *a, **k):
        calls.append(fd)
        fh = real_fdopen(fd, *a, **k)
        return fh if len(calls) == 1 else Full(fh)

    monkeypatch.setattr(os, "fdopen", fdopen)
    with pytest.raises(InputError, match=r"cannot write .*b\.txt: No space left on device"):
        write_outputs(tmp_path, {"a.txt": "new a", "b.txt": "new b"})
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
    assert (tmp_path / "a.txt").read_text() == "old a" and (tmp_path / "b.txt").read_text() == "old b"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_out_is_one_line_and_keeps_the_earlier_result(tmp_path):
    write_outputs(tmp_path, {"a.txt": "old"})
    tmp_path.chmod(0o555)
    try:
        with pytest.raises(InputError, match=r"cannot write .*a\.txt: Permission denied") as exc:
            write_outputs(tmp_path, {"a.txt": "new"})
    finally:
        tmp_path.chmod(0o755)
    assert "\n" not in str(exc.value)
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"] and (tmp_path / "a.txt").read_text() == "old"


def test_out_that_is_a_file_is_one_line(tmp_path):
    from gaitjax.cli._common import make_dir

    out = tmp_path / "result"
    out.write_text("keep")
    with pytest.raises(InputError, match=r"cannot create output folder .*result"):
        make_dir(out)
    with pytest.raises(InputError, match=r"cannot write .*result/x"):
        write_outputs(out, {"x": "y"})
    assert out.read_text() == "keep"


# ---- the library readers: one row a case, each an InputError of one line naming the file ----

import json  # noqa: E402

import numpy as np  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from gaitjax._data.bvh import parse_bvh  # noqa: E402
from gaitjax._data.model_json import read_camera, read_segments  # noqa: E402
from gaitjax._data.openpose import read_keypoint_file, read_openpose  # noqa: E402
from gaitjax._model.body import SEGMENT_NAMES  # noqa: E402

#: Hypothesis examples a fuzz test: a short profile by default, ``GAITJAX_FUZZ_EXAMPLES=2000`` for the long one.
FUZZ = int(os.environ.get("GAITJAX_FUZZ_EXAMPLES", "60"))


def one_line_input_error(fn, *args, names=()):
    """``fn(*args)`` raises InputError (not any other exception) with one line naming ``names``."""
    with pytest.raises(InputError) as exc:
        fn(*args)
    msg = str(exc.value)
    assert "\n" not in msg.strip() and "Traceback" not in msg, msg
    for name in names:
        assert str(name) in msg, (name, msg)
    return msg


def person(kp):
    return json.dumps({"version": 1.3, "people": [{"pose_keypoints_2d": kp}]})


GOOD_KP = [float(v) for v in np.tile([100.0, 200.0, 0.9], 25)]


@pytest.mark.parametrize("text, words", [
    (person(GOOD_KP)[:40], ["JSON"]),                                  # truncated
    (json.dumps({"people": []}), ["empty 'people'"]),
    (person(GOOD_KP[:74]), ["74 numbers"]),
    (person(GOOD_KP[:-1] + ["nan"]), ["non-finite"]),
    (person(GOOD_KP[:-1] + ["x"]), ["not a number"]),
    (person(GOOD_KP[:-1] + [1e400]), ["non-finite"]),
    (json.dumps([[[[[]]]]]), ["no 'people' list"]),                    # deep nesting, wrong type
    (json.dumps({"people": [7]}), ["pose_keypoints_2d"]),
])
def test_openpose_file_rows(tmp_path, text, words):
    path = tmp_path / "f_000000000003_keypoints.json"
    path.write_text(text)
    msg = one_line_input_error(read_keypoint_file, path, names=[path])
    for w in words:
        assert w in msg, msg


def test_openpose_non_utf8_and_negative_confidence(tmp_path):
    bad = tmp_path / "bytes"
    bad.mkdir()
    (bad / "a_000000000000_keypoints.json").write_bytes(b'{"people": [\xff\xfe]}')
    one_line_input_error(read_keypoint_file, bad / "a_000000000000_keypoints.json", names=["a_000000000000"])
    neg = tmp_path / "neg"
    neg.mkdir()
    for f in range(3):
        kp = list(GOOD_KP)
        if f == 1:
            kp[3 * 4 + 2] = -0.5
        (neg / f"a_{f:012d}_keypoints.json").write_text(person(kp))
    one_line_input_error(read_openpose, neg, names=["frame 1", "a_000000000001_keypoints.json", "-0.5"])


def test_empty_people_in_every_frame_and_a_folder_of_10000_empty_files(tmp_path):
    empty = tmp_path / "empty_people"
    empty.mkdir()
    for f in range(5):
        (empty / f"a_{f:012d}_keypoints.json").write_text('{"people": []}')
    one_line_input_error(read_openpose, empty, names=["a_000000000000_keypoints.json"])
    many = tmp_path / "many"
    many.mkdir()
    for f in range(10_000):
        (many / f"a_{f:012d}_keypoints.json").touch()
    one_line_input_error(read_openpose, many, names=["a_000000000000_keypoints.json"])


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats(allow_nan=True)
    | st.text(max_size=5) | st.sampled_from(["nan", "NaN", "inf", "1e999"]),
    lambda kids: st.lists(kids, max_size=6) | st.dictionaries(st.text(max_size=4), kids, max_size=4),
    max_leaves=30)


@settings(max_examples=FUZZ, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(kp=st.lists(json_values, min_size=70, max_size=80) | json_values, cut=st.integers(0, 3000),
       garbage=st.binary(max_size=8))
def test_fuzz_openpose_file(tmp_path, kp, cut, garbage):
    """Random keypoint lists (wrong types, huge numbers, NaN strings, nesting), truncations and
    non-UTF-8 bytes: a (25, 3) finite array or a one-line InputError naming the file."""
    text = person(kp).encode()
    path = tmp_path / "x_000000000000_keypoints.json"
    path.write_bytes(text[:cut] + garbage if cut < len(text) else text)
    try:
        arr = read_keypoint_file(path)
    except InputError as exc:
        assert "\n" not in str(exc).strip() and str(path) in str(exc)
    else:
        assert arr.shape == (25, 3) and np.all(np.isfinite(arr))




@pytest.mark.parametrize("old, new", [
    ("1 90 0 0 0 0 10 0 0", "1 90 0 0 0 0 10"),                          # more channels than values
    ("Frame Time: 0.01", "Frame Time: 0"),
    ("JOINT thigh", "JOINT hip"),                                       # a joint named as its own ancestor
])
def test_bvh_rows(old, new):
    assert old in BVH
    one_line_input_error(parse_bvh, BVH.replace(old, new), "walk.bvh", names=["walk.bvh"])


def test_bvh_with_0_frames_parses_as_a_skeleton(tmp_path):
    """The reader accepts ``Frames: 0`` (a skeleton without motion); rejecting it is the
    consumer's job: ``load_bvh_joints`` says so in one line (``evaluate``'s row in
    tests/test_hostile_cli.py)."""
    from gaitjax._data.bvh_joints import load_bvh_joints

    cut = BVH.index("Frames: 2")
    bvh = parse_bvh(BVH[:cut] + "Frames: 0\nFrame Time: 0.01\n", "walk.bvh")
    assert bvh.motion.shape == (0, 9)
    path = tmp_path / "walk.bvh"
    path.write_text(BVH[:cut] + "Frames: 0\nFrame Time: 0.01\n")
    one_line_input_error(load_bvh_joints, path, names=[path, "Frames: 0"])


@settings(max_examples=FUZZ, deadline=None)
@given(cut=st.integers(0, len(BVH)), junk=st.sampled_from(["", "nan", "1e999", "{", "}", "\xff", "-", "CHANNELS 99"]),
       at=st.integers(0, len(BVH)))
def test_fuzz_bvh(cut, junk, at):
    text = (BVH[:at] + junk + BVH[at:])[: cut + len(junk)]
    try:
        parse_bvh(text, "fuzz.bvh")
    except InputError as exc:
        assert "\n" not in str(exc).strip() and "fuzz.bvh" in str(exc)


@pytest.mark.parametrize("field, value", [("fx", 0), ("fy", -1.0), ("fx", float("nan"))])
def test_camera_rows(tmp_path, field, value):
    cam = {"fx": 1000.0, "fy": 1000.0, "cx": 320.0, "cy": 240.0, field: value}
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(cam))
    one_line_input_error(read_camera, path, names=[path, field])


@pytest.mark.parametrize("value", [-0.3, float("nan"), 0.0, float("inf")])
def test_segment_rows(tmp_path, value):
    lengths = {name: 0.4 for name in SEGMENT_NAMES}
    lengths[SEGMENT_NAMES[9]] = value
    path = tmp_path / "segments.json"
    path.write_text(json.dumps(lengths))
    one_line_input_error(read_segments, path, names=[path, SEGMENT_NAMES[9]])
