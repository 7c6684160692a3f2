"""--scheduler: the work runs as tasks on a real Dask scheduler and worker, started here on 127.0.0.1."""

import hashlib
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("distributed")

import usd_hairfield  # noqa: E402
from usd_hairfield.io import hair_prim  # noqa: E402
from usd_hairfield.pipeline import distributed as runners  # noqa: E402
from usd_hairfield.cli import main  # noqa: E402
from test_motion_clips import wobbling_ball  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@pytest.fixture(scope="module")
def scheduler():
    """``dask scheduler`` and one ``dask worker`` (importing this checkout), stopped by their ids.

    The worker runs under Dask's nanny, which sets OMP/OPENBLAS threads to 1 in its workers: the
    field solve runs BLAS on one thread anyway, so the bytes still match a local run.
    """
    from distributed import Client

    address = f"tcp://127.0.0.1:{free_port()}"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    quiet = {"env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    processes = [subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1",
                                   "--port", address.rsplit(":", 1)[1], "--no-dashboard"], **quiet)]
    try:
        processes.append(subprocess.Popen([sys.executable, "-m", "dask", "worker", address, "--nworkers", "1",
                                           "--nthreads", "1", "--no-dashboard"],
                                          **quiet))
        with Client(address, timeout=60) as client:
            client.wait_for_workers(1, timeout=60)
        yield address
    finally:
        for process in reversed(processes):
            os.kill(process.pid, 15)
            process.wait(timeout=30)


def digests(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_run_on_a_dask_scheduler_writes_the_same_bytes_as_a_local_run(tmp_path, scheduler):
    local, remote = tmp_path / "local", tmp_path / "remote"
    for folder in (local, remote):
        folder.mkdir()
        wobbling_ball(folder / "ball.usda", 6)
    usd_hairfield.process(local / "ball.usda")
    result = usd_hairfield.process(remote / "ball.usda", scheduler=scheduler)
    assert result.hairs == 1500
    assert digests(remote) == digests(local)
    assert len(digests(local)) == 1 + 6 + 3


def test_an_unreachable_scheduler_is_one_error_line_and_nothing_is_written(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(runners, "CONNECT_TIMEOUT", 2)
    source = wobbling_ball(tmp_path / "ball.usda", 3)
    assert main(["process", str(source), "--scheduler", f"tcp://127.0.0.1:{free_port()}"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot reach the Dask scheduler at tcp://127.0.0.1:" in err[0], err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ball.usda"]


def _chunk_tasks_of_a_remote_run_matching_a_local_one(tmp_path, scheduler) -> int:
    """Process the same 2-frame ball here and on ``scheduler``; check the bytes match and return how
    many chunk-growing tasks the cluster ran."""
    from distributed import Client, get_task_stream

    local, remote = tmp_path / "local", tmp_path / "remote"
    for folder in (local, remote):
        folder.mkdir()
        wobbling_ball(folder / "ball.usda", 2)
    usd_hairfield.process(local / "ball.usda")
    with Client(scheduler, timeout=60) as client, get_task_stream(client) as tasks:
        usd_hairfield.process(remote / "ball.usda", scheduler=scheduler)
    assert digests(remote) == digests(local)
    return len([t for t in tasks.data if t["key"].startswith("_grow_shared")])


def test_a_large_coats_chunks_grow_as_tasks_and_give_the_same_bytes(tmp_path, scheduler, monkeypatch):
    """Just above a (patched) chunk size, the coat is curves_0000 … curves_0002, grown on the worker."""
    from pxr import Usd

    monkeypatch.setattr(hair_prim, "CHUNK_HAIRS", 600)
    assert _chunk_tasks_of_a_remote_run_matching_a_local_one(tmp_path, scheduler) == 3
    stage = Usd.Stage.Open(str(tmp_path / "local" / "ball.hair.usdc"))
    assert sorted(c.GetName() for c in stage.GetPrimAtPath("/Ball_hair").GetChildren()) == [
        "curves_0000", "curves_0001", "curves_0002", "curves_proxy", "field"]


def test_one_coat_is_cut_into_a_piece_per_worker_slot_with_the_same_bytes(tmp_path, scheduler, monkeypatch):
    from usd_hairfield.pipeline import parallel

    monkeypatch.setattr(parallel, "MIN_PARALLEL_HAIRS", 1000)
    monkeypatch.setattr(runners.DaskRunner, "slots", 3)  # as if the cluster ran three tasks at once
    assert _chunk_tasks_of_a_remote_run_matching_a_local_one(tmp_path, scheduler) == 3
