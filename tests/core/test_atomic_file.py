"""Writes go through a temporary file and a rename: an interrupted write never leaves half a file
in place of a good one."""

import os
import subprocess
import textwrap

import pytest

from addon.core import atomic_file
from addon.core.atomic_file import write_atomically
from headless.launch import python_command
from tests.conftest import REPO


def test_writes_and_replaces(tmp_path):
    path = tmp_path / "a.owv"
    write_atomically(str(path), b"old")
    write_atomically(str(path), b"new stream")
    assert path.read_bytes() == b"new stream" and os.listdir(tmp_path) == ["a.owv"]


@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_failed_write_keeps_the_old_file_and_no_temporary(tmp_path, monkeypatch, error):
    path = tmp_path / "a.owv"
    path.write_bytes(b"the good stream")
    real_fsync = os.fsync

    def failing_fsync(fd):
        real_fsync(fd)
        raise error

    monkeypatch.setattr(atomic_file.os, "fsync", failing_fsync)
    with pytest.raises(type(error)):
        write_atomically(str(path), b"x" * 1_000_000)
    assert path.read_bytes() == b"the good stream" and os.listdir(tmp_path) == ["a.owv"]


def test_a_killed_writer_leaves_the_old_file_in_place(tmp_path):
    """SIGKILL while the new bytes are on disk but not yet renamed: the old file is untouched."""
    path = tmp_path / "a.owv"
    path.write_bytes(b"the good stream")
    script = textwrap.dedent(f"""
        import os, sys, time
        sys.path.insert(0, {REPO!r})
        from addon.core import atomic_file
        def slow_fsync(fd):
            print("written", flush=True)
            time.sleep(60)
        atomic_file.os.fsync = slow_fsync
        atomic_file.write_atomically({str(path)!r}, b"y" * 5_000_000)
    """)
    (tmp_path / "writer.py").write_text(script)
    writer = subprocess.Popen(python_command(str(tmp_path / "writer.py")), stdout=subprocess.PIPE, text=True)
    try:
        assert "written" in iter(lambda: writer.stdout.readline().strip(), "")  # after a Blender binary's banner
    finally:
        writer.kill()
        writer.wait()
    assert path.read_bytes() == b"the good stream"
    leftovers = [name for name in os.listdir(tmp_path) if name not in ("a.owv", "writer.py")]
    assert all(name.startswith(".a.owv.") and name.endswith(".tmp") for name in leftovers)
