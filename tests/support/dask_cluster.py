"""A real local Dask cluster, started by the standard command line (`dask scheduler`, `dask
worker`) on 127.0.0.1 and a free port, for the tests and the benchmarks; stopped by pid."""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path


def dask_exe() -> str:
    exe = Path(sys.executable).parent / "dask"
    assert exe.exists(), "the dask command is not installed: pip install '.[cluster]'"
    return str(exe)


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _stop(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def local_cluster(workers: int, workdir: Path, threads: int = 1) -> Iterator[str]:
    """Yield the scheduler's address once `workers` worker processes have joined it."""
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    workdir.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    procs: list[subprocess.Popen[bytes]] = []
    logs = []
    try:
        log = open(workdir / "scheduler.log", "wb")  # noqa: SIM115 (closed below)
        logs.append(log)
        procs.append(subprocess.Popen(
            [dask_exe(), "scheduler", "--host", "127.0.0.1", "--port", str(port),
             "--no-dashboard"], stdout=log, stderr=subprocess.STDOUT, env=env,
            cwd=workdir))
        for k in range(workers):
            log = open(workdir / f"worker-{k}.log", "wb")  # noqa: SIM115 (closed below)
            logs.append(log)
            procs.append(subprocess.Popen(
                [dask_exe(), "worker", address, "--host", "127.0.0.1", "--nthreads",
                 str(threads), "--nworkers", "1", "--no-dashboard", "--name", f"w{k}",
                 "--local-directory", str(workdir / f"w{k}")],
                stdout=log, stderr=subprocess.STDOUT, env=env, cwd=workdir))
        with Client(address, timeout="120s", set_as_default=False) as client:
            client.wait_for_workers(workers, timeout=300)
        yield address
    finally:
        for proc in reversed(procs):  # workers first, the scheduler last
            _stop(proc)
        for log in logs:
            log.close()
