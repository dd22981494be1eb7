"""``usdwear process --dask`` against a local run, on a cluster started from the command line.

    python benchmarks/dask_check.py [--stage kitchen] [--resolution 256] [--rays 16]
                                    [--kill-worker] [--interrupt]

What it does, in a temp folder (the repo is never touched):

1. copies the sample stage twice (three times with ``--kill-worker``);
2. runs ``usdwear process`` on the first copy, timed (this machine, one process);
3. starts ``dask scheduler`` and two ``dask worker ADDRESS --nthreads 1`` processes from the
   command line, as docs/dask.md shows (``--preload usdwear.pipeline``: imported once at start, not
   timed in the first task; ``--no-nanny``: a killed worker stays dead, so its task really
   moves to the other one);
4. runs ``usdwear process --dask ADDRESS`` on the second copy, timed, and compares the
   overlay and every file of the texture folder (caches aside) with the local run's;
5. ``--kill-worker``: runs on the third copy, and as soon as one worker has started writing a
   mesh (its journal appears in the texture folder) kills it (SIGKILL); the scheduler gives
   the mesh to the other worker; the bytes are compared again, and what the killed worker
   left (temp files, its journal) must be gone after the run;
6. ``--interrupt``: runs on a fourth copy and sends the client SIGINT (Ctrl-C) once a worker
   writes; the run must exit 130 without an overlay, and the next cluster run must give the
   local bytes with nothing of the interrupted one left (its workers' journals swept).

Exit status 0 only if every comparison holds. The stage's folder, cache and texture folder
are on this machine's disk, which every worker here shares.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from machine import describe

REPO = Path(__file__).resolve().parents[1]
SAMPLES = REPO / "sample_stages"
JOURNAL = ".run-"


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _dask(*arguments: str) -> list[str]:
    """The ``dask`` command of this interpreter's environment."""
    return [str(Path(sys.executable).with_name("dask")), *arguments]


def _usdwear(*arguments: str) -> list[str]:
    return [sys.executable, "-m", "usdwear", *arguments]


def _output(folder: Path, stage: str) -> dict[str, bytes]:
    """Relative name -> bytes of the overlay and of every file of the texture folder but
    the caches (journals and temp files included: none may be left)."""
    files = {f"{stage}.wear.usda": (folder / f"{stage}.wear.usda").read_bytes()}
    textures = folder / f"{stage}_wear"
    for path in sorted(textures.rglob("*")):
        relative = path.relative_to(textures)
        if path.is_file() and relative.parts[0] != ".cache":
            files[f"{stage}_wear/{relative.as_posix()}"] = path.read_bytes()
    return files


def _compare(name: str, ours: dict, theirs: dict) -> bool:
    missing, extra = sorted(set(ours) - set(theirs)), sorted(set(theirs) - set(ours))
    differ = [k for k in ours if k in theirs and ours[k] != theirs[k]]
    same = not (missing or extra or differ)
    print(
        f"{name}: {len(theirs)} files, "
        + ("byte-identical to the local run" if same else "DIFFERENT")
        + "".join(f"\n  missing {k}" for k in missing)
        + "".join(f"\n  extra {k}" for k in extra)
        + "".join(f"\n  differs {k}" for k in differ)
    )
    return same


def _timed(command: list[str]) -> float:
    started = time.monotonic()
    subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
    return time.monotonic() - started


class Cluster:
    """``dask scheduler`` and ``dask worker`` processes, started and stopped by this script."""

    def __init__(self, workers: int, folder: Path):
        port = _free_port()
        self.address = f"tcp://127.0.0.1:{port}"
        self.logs = folder
        self.scheduler = self._start(
            "scheduler",
            _dask("scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"),
        )
        self._wait_for_port(port)
        self.workers = [
            self._start(
                f"worker{n}",
                _dask(
                    "worker",
                    self.address,
                    "--nthreads",
                    "1",
                    "--no-nanny",
                    "--no-dashboard",
                    "--name",
                    f"worker{n}",
                    "--preload",
                    "usdwear.pipeline",
                ),  # fmt: skip
            )
            for n in range(workers)
        ]
        self._wait_for_workers(workers)

    def _start(self, name: str, command: list[str]) -> subprocess.Popen:
        log = open(self.logs / f"{name}.log", "wb")  # noqa: SIM115 (closed with the process)
        return subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT)

    def _wait_for_port(self, port: int, seconds: float = 60) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            with socket.socket() as probe:
                if probe.connect_ex(("127.0.0.1", port)) == 0:
                    return
            time.sleep(0.2)
        raise RuntimeError(f"dask scheduler did not listen on {port}: see {self.logs}")

    def _wait_for_workers(self, count: int) -> None:
        import distributed

        with distributed.Client(self.address, timeout="60s") as client:
            client.wait_for_workers(count, timeout=120)

    def stop(self) -> None:
        for process in [*self.workers, self.scheduler]:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)  # dask's own clean shutdown
        for process in [*self.workers, self.scheduler]:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _kill_when_writing(run: subprocess.Popen, workers: list, textures: Path):
    """SIGKILL the first of ``workers`` whose own journal (``.run-<host>-<pid>-...``) appears
    in the texture folder, i.e. that has started writing a mesh; return it (None: the run
    ended first)."""
    while run.poll() is None:
        try:
            names = [n for n in os.listdir(textures) if n.startswith(JOURNAL)]
        except OSError:
            names = []
        for worker in workers:
            if any(f"-{worker.pid}-" in n for n in names):
                worker.kill()
                worker.wait()
                return worker
        time.sleep(0.005)
    return None


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stage", default="kitchen", help="a sample_stages/ scene")
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--rays", type=int, default=16)
    parser.add_argument("--kill-worker", action="store_true")
    parser.add_argument("--interrupt", action="store_true")
    args = parser.parse_args()
    print(describe())
    flags = ["--resolution", str(args.resolution), "--rays", str(args.rays)]
    ok = True
    with tempfile.TemporaryDirectory(prefix="usdwear-dask-") as temp:
        temp = Path(temp)
        copies = {}
        names = ["local", "cluster"] + ["killed"] * args.kill_worker + ["stopped"] * args.interrupt
        for name in names:
            copies[name] = temp / name
            shutil.copytree(SAMPLES / args.stage, copies[name])
        stage = lambda name: str(copies[name] / f"{args.stage}.usda")  # noqa: E731

        local = _timed(_usdwear("process", stage("local"), *flags))
        print(f"{args.stage} at {args.resolution}^2, {args.rays} rays: local run {local:.1f} s")
        reference = _output(copies["local"], args.stage)

        cluster = Cluster(2, temp)
        try:
            print(f"cluster: dask scheduler at {cluster.address}, 2 x dask worker --nthreads 1")
            command = _usdwear("process", stage("cluster"), *flags, "--dask", cluster.address)
            remote = _timed(command)
            print(f"2-worker cluster run {remote:.1f} s ({local / remote:.2f}x the local run)")
            ok &= _compare("cluster", reference, _output(copies["cluster"], args.stage))

            if args.kill_worker:
                command = _usdwear("process", stage("killed"), *flags, "--dask", cluster.address)
                started = time.monotonic()
                run = subprocess.Popen(command, stdout=subprocess.DEVNULL)
                textures = copies["killed"] / f"{args.stage}_wear"
                killed = _kill_when_writing(run, cluster.workers, textures)
                status = run.wait()
                seconds = time.monotonic() - started
                print(
                    "--kill-worker: "
                    + (
                        f"worker{cluster.workers.index(killed)} (pid {killed.pid}) killed "
                        "(SIGKILL) while writing a mesh"
                        if killed
                        else "NO worker was killed (the run ended first)"
                    )
                    + f"; the run exited {status} after {seconds:.1f} s"
                )
                ok &= killed is not None and status == 0
                ok &= _compare("killed worker", reference, _output(copies["killed"], args.stage))

            if args.interrupt:
                command = _usdwear("process", stage("stopped"), *flags, "--dask", cluster.address)
                run = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
                textures = copies["stopped"] / f"{args.stage}_wear"
                while run.poll() is None and not any(
                    n.startswith(JOURNAL)
                    for n in (os.listdir(textures) if textures.is_dir() else [])
                ):
                    time.sleep(0.005)
                run.send_signal(signal.SIGINT)
                run.communicate()
                overlay = copies["stopped"] / f"{args.stage}.wear.usda"
                print(
                    f"--interrupt: the client got SIGINT while a worker wrote; exit "
                    f"{run.returncode}, overlay "
                    + ("WRITTEN" if overlay.exists() else "not written")
                )
                ok &= run.returncode == 130 and not overlay.exists()
                subprocess.run(command, check=True, stdout=subprocess.DEVNULL)
                ok &= _compare(
                    "run after the interrupted one",
                    reference,
                    _output(copies["stopped"], args.stage),
                )
        finally:
            cluster.stop()
    print("OK" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
