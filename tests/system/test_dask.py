"""Sweeps on Dask: a real scheduler and two workers on 127.0.0.1 give the in-process results.

The cluster is ``dask scheduler --port 0`` and two ``dask worker`` processes (no nanny: a
worker killed is gone, and its tasks must be run again by the other). Every process started
here is shut down, and checked gone; the scheduler and workers also stop by themselves when
idle or orphaned (``--idle-timeout``, ``--death-timeout``), should a test crash. The idle
timeout is long: between two tests that use the cluster, the in-process half of a comparison
runs with no client connected, and on a loaded machine it took more than the two minutes the
timeout once was (the scheduler shut down and the next test could not connect).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import psutil
import pytest

from motes.cli.main import main
from motes.scene import builtin
from motes.scene.schema import load_scene
from motes.study.pool import InProcess, OnDask
from motes.study.rows import CSV_COLUMNS, TIMING_COLUMNS
from motes.study.scene_study import plan_sweep, study_scene

pytestmark = pytest.mark.slow  # starting a cluster takes seconds

DASK = str(Path(sys.executable).parent / "dask")
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1"}
STUDY = [
    "hanging-spring", "--horizon", "0.2", "--dts", "0.01", "0.005",
    "--integrators", "semi-implicit-euler", "rk4", "dopri5",
]  # fmt: skip


class Cluster:
    """A scheduler and ``workers`` worker processes on 127.0.0.1, started and stopped here."""

    def __init__(self, folder: Path, workers: int = 2) -> None:
        info = folder / "scheduler.json"
        self.processes: list[subprocess.Popen[bytes]] = []
        self.scheduler = self.start(
            [DASK, "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(info), "--idle-timeout", "1800s"]
        )  # fmt: skip
        deadline = time.monotonic() + 60
        while not info.exists() or not info.read_text().strip():
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        self.address = json.loads(info.read_text())["address"]
        worker = [DASK, "worker", self.address, "--nthreads", "1", "--no-nanny",
                  "--no-dashboard", "--host", "127.0.0.1", "--death-timeout", "30s"]  # fmt: skip
        self.workers = [self.start([*worker, "--name", f"w{i}"]) for i in range(workers)]
        self.wait_for_workers(workers)

    def start(self, command: list[str]) -> subprocess.Popen[bytes]:
        process = subprocess.Popen(
            command, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        self.processes.append(process)
        return process

    def client(self):  # type: ignore[no-untyped-def]
        from distributed import Client

        return Client(self.address, timeout="20s")

    def wait_for_workers(self, count: int) -> None:
        with self.client() as client:
            client.wait_for_workers(count, timeout=60)

    def stop(self) -> None:
        """SIGTERM every process (workers first: a worker whose scheduler is gone first tries to
        reach it again), SIGKILL what is left after 20 s; check that all are gone."""
        for process in reversed(self.processes):
            if process.poll() is None:
                process.send_signal(signal.SIGTERM)
            try:
                process.wait(timeout=20)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=20)
        assert all(p.poll() is not None for p in self.processes)
        assert not [p.pid for p in self.processes if psutil.pid_exists(p.pid)
                    and psutil.Process(p.pid).status() != psutil.STATUS_ZOMBIE]  # fmt: skip


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    running = Cluster(tmp_path_factory.mktemp("cluster"))
    try:
        yield running
    finally:
        running.stop()


def csv_without_timing(path: Path) -> list[tuple[str, ...]]:
    """The CSV's lines without the timing columns, as text: compared bit for bit."""
    keep = [i for i, c in enumerate(CSV_COLUMNS) if c not in TIMING_COLUMNS]
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == list(CSV_COLUMNS)
    return [tuple(line.split(",")[i] for i in keep) for line in lines[1:]]


def run(args: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(args)
    return status, out.getvalue()


def test_a_scene_study_on_the_cluster_is_the_in_process_study(cluster, tmp_path):
    status, shown = run(["study", *STUDY, "--scheduler", cluster.address, "--out",
                         str(tmp_path / "cluster")])  # fmt: skip
    assert status == 0, shown
    assert run(["study", *STUDY, "--workers", "1", "--out", str(tmp_path / "here")])[0] == 0
    remote = csv_without_timing(tmp_path / "cluster" / "study.csv")
    assert remote == csv_without_timing(tmp_path / "here" / "study.csv")
    assert len(remote) == 6
    print(shown)  # the output of the Dask run, for the record (pytest -s)


def test_the_five_problem_study_on_the_cluster_is_the_in_process_study(cluster, tmp_path):
    for where, option in (
        ("cluster", ["--scheduler", cluster.address]),
        ("here", ["--workers", "1"]),
    ):
        status, _ = run(["study", "--quick", "--out", str(tmp_path / where), *option])
        assert status == 0
    remote = csv_without_timing(tmp_path / "cluster" / "study.csv")
    assert remote == csv_without_timing(tmp_path / "here" / "study.csv") and len(remote) > 100


def test_a_batch_replay_on_the_cluster_is_the_in_process_batch(cluster, tmp_path):
    files = []
    for name in ("bridge", "orbits"):
        files.append(str(tmp_path / f"{name}.rrd"))
        assert (
            main(["run", name, "--frames", "60", "--record-every", "10", "--out", files[-1]]) == 0
        )
    (tmp_path / "broken.rrd").write_text("not a recording")
    batch = [*files, str(tmp_path / "broken.rrd")]
    status, remote = run(["replay", *batch, "--scheduler", cluster.address])
    assert (status, run(["replay", *batch, "--workers", "1"])) == (2, (2, remote))
    lines = remote.splitlines()
    assert [line.split(":")[0] for line in lines[:3]] == batch  # in the order given
    assert "identical" in lines[0] and "identical" in lines[1] and "unreadable" in lines[2]
    assert lines[3] == "2 of 3 reproduce"
    assert run(["replay", *files, "--scheduler", cluster.address]) == (
        0, "\n".join([*lines[:2], "2 of 2 reproduce", ""]),
    )  # fmt: skip
    print(remote)


def test_a_worker_killed_mid_sweep_loses_nothing(tmp_path):
    scene = load_scene(builtin.resolve("bridge"))
    integrators = ["semi-implicit-euler", "velocity-verlet", "rk4", "pefrl"]
    sweep = plan_sweep(scene, "bridge", integrators, [0.01, 0.005, 0.0025, 0.00125], 1.0)
    expected = study_scene(sweep, InProcess()).rows
    killable = Cluster(tmp_path, workers=2)
    try:
        with killable.client() as client:
            pids = client.run(os.getpid)  # worker address -> process id
            victim = next(iter(pids))
            progress: list[int] = []
            result = {}
            thread = threading.Thread(
                target=lambda: result.update(
                    rows=study_scene(sweep, OnDask(client), lambda d, t: progress.append(d)).rows
                )
            )
            thread.start()
            deadline = time.monotonic() + 60
            while not (progress and client.processing().get(victim)):
                assert time.monotonic() < deadline and thread.is_alive(), "no task to interrupt"
                time.sleep(0.005)
            done_at_kill = progress[-1]
            os.kill(pids[victim], signal.SIGKILL)
            thread.join(timeout=120)
            assert not thread.is_alive()
            assert len(client.scheduler_info()["workers"]) == 1  # the victim is gone
        assert 0 < done_at_kill < len(expected) + 3
        rows = result["rows"]
        assert [(r.integrator, r.dt, r.error, r.force_evaluations) for r in rows] == [
            (r.integrator, r.dt, r.error, r.force_evaluations) for r in expected
        ]
    finally:
        killable.stop()


def test_a_local_cluster_is_closed_by_the_command_and_leaves_no_process(tmp_path):
    before = {p.pid for p in psutil.Process().children(recursive=True)}
    status, _ = run(["study", *STUDY, "--workers", "2", "--out", str(tmp_path / "local")])
    assert status == 0
    deadline = time.monotonic() + 20
    while True:
        left = [p for p in psutil.Process().children(recursive=True) if p.pid not in before
                and "resource_tracker" not in " ".join(p.cmdline())]  # fmt: skip
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.2)
    assert not left, [p.cmdline() for p in left]


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("motes.study.pool.CONNECT_TIMEOUT", "1s")
    args = ["study", *STUDY, "--scheduler", "tcp://127.0.0.1:9", "--out", str(tmp_path / "x")]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith("error: --scheduler tcp://127.0.0.1:9: cannot connect")
        and err.count("\n") == 1
    )


WORKER_NUMBA = """\
import numba  # as the motes command's main module does: spawned workers import it again

from motes.study.pool import open_pool


def seen():
    import os

    import numba

    return os.environ.get("NUMBA_NUM_THREADS"), numba.config.NUMBA_NUM_THREADS


if __name__ == "__main__":
    with open_pool(workers=2) as pool:
        print(*pool.client.submit(seen, pure=False).result())
"""


def test_a_local_cluster_worker_environment_agrees_with_its_numba(tmp_path):
    """Dask sets a worker's environment only after the spawned process has imported its parent's
    main module; under ``motes`` (and ``python -m motes``) that imports numba, which reads its
    thread count then. An environment set later that contradicts it (NUMBA_NUM_THREADS=1 against
    numba's 2) made the worker's next compile raise once numba's threads ran: a study whose
    workers had a kernel to compile failed (here, right after a kernel's source changed)."""
    script = tmp_path / "worker_numba.py"
    script.write_text(WORKER_NUMBA)
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_NUM_THREADS"}
    done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True,
                          timeout=300)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    variable, configured = done.stdout.split()
    assert variable in ("None", configured), (variable, configured)


@pytest.mark.parametrize("option", [["--workers", "2"], ["--scheduler", "tcp://127.0.0.1:9"]])
def test_without_the_cluster_extra_a_cluster_option_names_the_extra(option, tmp_path, capsys,
                                                                    monkeypatch):  # fmt: skip
    monkeypatch.setattr("motes.study.pool.has_cluster_extra", lambda: False)
    assert main(["study", *STUDY, *option, "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'motes[cluster]'" in err, err
    assert not (tmp_path / "x").exists()


def test_without_the_cluster_extra_the_default_runs_in_this_process(monkeypatch):
    from motes.study.pool import open_pool

    monkeypatch.setattr("motes.study.pool.has_cluster_extra", lambda: False)
    with open_pool() as pool:
        assert isinstance(pool, InProcess)


def test_workers_are_bounded_by_the_cores(capsys, tmp_path):
    from motes.study.pool import WORKERS_PER_CORE, cores

    most = WORKERS_PER_CORE * cores()
    assert main(["study", *STUDY, "--workers", str(most + 1), "--out", str(tmp_path / "x")]) == 2
    assert capsys.readouterr().err == (
        f"error: --workers: at most {most} on this machine ({WORKERS_PER_CORE} a core), "
        f"got {most + 1}\n"
    )
    assert not (tmp_path / "x").exists()


def test_a_game_and_an_in_process_sweep_never_import_dask(tmp_path):
    probe = (
        "import sys\n"
        "from motes.cli.main import main\n"
        f"assert main(['run', 'bounce', '--frames', '5', '--no-record']) == 0\n"
        f"assert main(['study', *{STUDY!r}, '--workers', '1', '--out', {str(tmp_path / 's')!r}]) == 0\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed')))\n"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                          timeout=300, cwd=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().splitlines()[-1] == "[]"
