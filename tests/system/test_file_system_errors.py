"""File-system errors are one line, exit 2, before any work (issue 14, case 11).

The tests run as whatever user the suite runs as, often root, for whom permissions do not
apply: real errors come from a 300-character file name (ENAMETOOLONG), ``/sys`` (sysfs refuses
new files, EACCES, even to root) and a read-only bind mount in a private mount namespace
(EROFS, where ``unshare`` allows it); an unsearchable directory is simulated.
"""

from __future__ import annotations

import errno
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from motes.cli.main import main

LONG = "n" * 300


def motes(args: list[str], capsys) -> tuple[int, list[str]]:
    status = main(args)
    return status, capsys.readouterr().err.splitlines()


def assert_one_line(status: int, err: list[str], *expected: str) -> None:
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith("error: ")
    for text in expected:
        assert text in err[0], err[0]


@pytest.mark.parametrize(
    "args",
    [
        ["run", f"{LONG}.toml"],
        ["check", LONG],
        ["replay", f"{LONG}.rrd"],
        ["view", f"{LONG}.rrd"],
        ["run", "projectile", "--out", f"{LONG}.rrd"],
    ],
    ids=["run", "check", "replay", "view", "out"],
)
def test_a_file_name_too_long_is_one_line(args, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_one_line(*motes(args, capsys), "File name too long")
    assert list(tmp_path.iterdir()) == []


def test_out_in_a_directory_that_refuses_new_files_is_one_line(capsys):
    if os.access("/sys", os.W_OK) and not Path("/sys/class").is_dir():
        pytest.skip("no sysfs here")
    status, err = motes(["run", "projectile", "--out", "/sys/motes-test.rrd"], capsys)
    assert_one_line(status, err, "--out /sys/motes-test.rrd: cannot write in /sys")


@pytest.mark.slow
def test_out_on_a_read_only_file_system_is_one_line_and_leaves_nothing(tmp_path):
    if shutil.which("unshare") is None:
        pytest.skip("no unshare")
    target = tmp_path / "ro"
    target.mkdir()
    script = (
        f"mount --bind {target} {target} && mount -o remount,bind,ro {target} && "
        f"exec {sys.executable} -m motes run projectile --out {target}/x.rrd"
    )
    result = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=120
    )
    if "mount" in result.stderr and result.returncode != 2:
        pytest.skip(f"no private read-only mount here: {result.stderr.strip()}")
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [
        f"error: --out {target}/x.rrd: cannot write in {target}: Read-only file system (errno 30)"
    ]
    assert list(target.iterdir()) == []


@pytest.fixture()
def unsearchable(tmp_path, monkeypatch) -> Path:
    """A directory whose entries cannot be looked up (as chmod 0o600 makes it for a user):
    os.stat and open of anything inside raise EACCES."""
    locked = tmp_path / "locked"
    locked.mkdir()
    real_stat, real_open = os.stat, os.open

    def refuse(path) -> None:
        if str(path).startswith(f"{locked}/"):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    def stat(path, *args, **kwargs):
        refuse(path)
        return real_stat(path, *args, **kwargs)

    def open_(path, *args, **kwargs):
        refuse(path)
        return real_open(path, *args, **kwargs)

    monkeypatch.setattr(os, "stat", stat)
    monkeypatch.setattr(os, "open", open_)
    return locked


@pytest.mark.parametrize("command", [["run"], ["check"], ["replay"], ["view"]], ids=lambda c: c[0])
def test_a_file_in_an_unsearchable_directory_is_one_line(command, unsearchable, capsys):
    name = "x.rrd" if command[0] in ("replay", "view") else "x.toml"
    assert_one_line(*motes([*command, str(unsearchable / name)], capsys), "Permission denied")


def test_out_in_an_unwritable_directory_is_one_line(unsearchable, tmp_path, capsys):
    status, err = motes(["run", "projectile", "--out", str(unsearchable / "x.rrd")], capsys)
    assert_one_line(status, err, "Permission denied")


@pytest.fixture()
def no_study(monkeypatch):
    """Fail the test if the study itself starts: the output must be checked before."""
    from motes.cli import study

    def refuse(*args, **kwargs):
        raise AssertionError("the study ran before its output directory was checked")

    monkeypatch.setattr(study, "study", refuse)


def test_study_out_naming_a_file_fails_before_the_study(tmp_path, capsys, no_study):
    existing = tmp_path / "study"
    existing.write_text("a file")
    status, err = motes(["study", "--quick", "--out", str(existing)], capsys)
    assert_one_line(status, err, "is a file, not a directory")
    assert existing.read_text() == "a file"


@pytest.mark.parametrize("out", ["/sys/motes-study", ""])
def test_study_out_that_cannot_be_written_fails_before_the_study(out, capsys, no_study):
    if out.startswith("/sys") and not Path("/sys/class").is_dir():
        pytest.skip("no sysfs here")
    assert_one_line(*motes(["study", "--quick", "--out", out], capsys), "--out")
