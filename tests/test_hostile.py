"""Hostile input and hostile output folders: one clear line, exit 2 / InputError, nothing partial."""

import os
import stat

import pytest

from gaitjax import InputError
from gaitjax._report.output import write_outputs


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
