"""Where a run's meshes are processed: threads of this process, or a Dask distributed cluster
(``process --dask ADDRESS``, ``ProcessOptions.dask``).

Both pools take ``submit(process_mesh, run, root, task)`` and hand back futures whose
``result()`` is ``process_mesh``'s; :func:`usdwear.pipeline.run._run_phases` reads them in
task order, so the records, the errors and the overlay are the same whatever ran the meshes.

On a cluster (:class:`DaskMeshes`):

- the **client** (this process) collects the meshes, submits one task per mesh and keeps
  everything the overlay depends on: authoring, the overlay lock, the inputs check, its own
  activity lock and the sweep (all in ``run.py``, as in a local run), so the overlay bytes are
  a local run's. Progress advances as tasks finish (``distributed.as_completed``);
- a **worker** opens the stage itself from its path (shared storage: stage, usage maps, look
  files, cache and texture folder at the same paths on every machine), once per run and
  worker process, and runs the very ``process_mesh`` a local run does: bake (the shared bake
  and pattern caches), derive, write (atomic, deterministic), so the texture bytes are a
  local run's. It never authors the overlay;
- **journals**: each task holds the texture folder's shared activity lock and keeps a journal
  of its own while it writes, as a separate ``process`` run does (farm scale-out with
  ``--only``). Every texture is named on disk before its first byte, by whoever writes it, and
  no sweep can run while a worker writes: a killed worker's or a killed client's files are
  removed by the next run that is alone in the folder;
- **retries**: a task whose worker dies is run again by the scheduler on another worker
  (``distributed.scheduler.allowed-failures``, default 3: then the mesh is reported failed).
  A task that *raises* is not retried (``retries=0``): a usdwear error is deterministic and
  would fail again; it is reported as a local run reports it (``--keep-going`` as locally);
- **abort** (Ctrl-C, an unsafe output folder): queued tasks are cancelled and a
  ``distributed.Event`` named by the run's token tells running ones to stop before their next
  story (what ``run.aborted`` does for threads).

Task keys are ``process_mesh-<run token>-<root id>-<mesh id>``: unique per run (two clients on
one cluster never share a task) and readable on the dashboard.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import socket
import struct
import threading
import uuid
from collections import OrderedDict
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

from pxr import Usd

from usdwear.errors import (
    InputsChangedError,
    OutputError,
    StorageError,
    UsageError,
    UsdwearError,
)
from usdwear.output import folder
from usdwear.pipeline.tasks import ProcessOptions
from usdwear.progress import Progress

log = logging.getLogger(__name__)

#: what installs Dask distributed with usdwear
INSTALL_HINT = 'pip install "usdwear[dask]"'
#: how long the client waits for the scheduler to answer: the probe's connection, then its
#: greeting (a scheduler greets in milliseconds; only a wrong address waits this long), then
#: Dask's own connection
CONNECT_TIMEOUT = "20s"
#: how long the probe waits for an HTTP reply once an address stayed silent (a web server
#: answers a request at once)
HTTP_PROBE_TIMEOUT = 2.0
#: the most a scheduler's greeting (Dask's handshake, one small message) can announce
_GREETING_MOST = 1 << 20
#: worker runs (an opened stage and its geometry) a worker process keeps, newest first
KEPT_WORKER_RUNS = 2


def check_options(options: ProcessOptions) -> None:
    """UsageError for a ``dask`` option no run can use: not an address, or Dask distributed
    not installed (the error names the extra that installs it)."""
    if options.dask is None:
        return
    if not isinstance(options.dask, str) or not options.dask.strip():
        raise UsageError(
            f"ProcessOptions.dask = {options.dask!r}: must be the address of a Dask scheduler "
            "(tcp://HOST:8786) or None"
        )
    _distributed()


def _distributed():
    try:
        import distributed
    except ImportError as error:
        raise UsageError(
            f"--dask needs Dask distributed, which cannot be imported ({error}): {INSTALL_HINT}"
        ) from None
    return distributed


def _seconds(timeout: str | float) -> float:
    """``"20s"`` / ``"500ms"`` / ``2`` in seconds, as Dask reads its timeouts."""
    from dask.utils import parse_timedelta

    return float(parse_timedelta(timeout, default="seconds"))


def _bad_address(address: str, found: str, *, start_one: bool = True) -> UsageError:
    hint = (
        f": start one with `dask scheduler`, and workers with `dask worker {address} --nthreads 1`"
        if start_one
        else ""
    )
    return UsageError(
        f"--dask {address}: {found}; --dask takes the address of a Dask scheduler "
        f"(tcp://HOST:8786){hint}"
    )


def probe_address(address: str) -> None:
    """UsageError naming what is at ``address`` unless a Dask scheduler may answer there: not
    a Dask address (its scheme or form), a host name that does not resolve, nothing listening,
    nothing answering within :data:`CONNECT_TIMEOUT`, an HTTP server, or a server that accepts
    connections but does not greet as a Dask scheduler does.

    A ``tcp://`` address is probed with a plain socket before Dask connects: a Dask scheduler
    writes its handshake as soon as it accepts a connection, so the probe only reads (it never
    sends a scheduler anything); only an address that stays silent gets an HTTP request.
    ``tls://`` addresses are probed up to the connection (the TLS handshake is Dask's), the
    other schemes not at all (Dask's connection, bounded by the same timeout, tells)."""
    from distributed.comm import parse_address, registry
    from distributed.comm.addressing import parse_host_port

    first = ("tcp", "tls", "inproc")
    schemes = [*first, *sorted(set(registry.backends) - set(first))]
    scheme, location = parse_address(address)
    if scheme not in registry.backends:
        raise _bad_address(
            address,
            f"not a Dask address: the scheme must be {', '.join(s + '://' for s in schemes)} "
            f"(not {scheme}://)",
            start_one=False,
        )
    if scheme not in ("tcp", "tls"):
        return
    try:
        host, port = parse_host_port(location)
        port = int(port)
    except (TypeError, ValueError):
        host, port = "", 0
    if not host or any(c.isspace() or c in "/?#@" for c in host) or not 0 < port < 65536:
        raise _bad_address(
            address,
            f"not a Dask address: {scheme}:// needs HOST:PORT (an address without a scheme "
            "is read as tcp://)",
            start_one=False,
        )
    timeout = _seconds(CONNECT_TIMEOUT)
    try:
        probe = socket.create_connection((host, port), timeout=timeout)
    except socket.gaierror as error:
        raise _bad_address(address, f"the host name {host} does not resolve ({error})") from None
    except ConnectionRefusedError:
        raise _bad_address(address, "nothing listens there (connection refused)") from None
    except TimeoutError:
        raise _bad_address(
            address,
            f"nothing accepts a connection there within {CONNECT_TIMEOUT} (no such machine, "
            "or a firewall drops the connection)",
        ) from None
    except OSError as error:
        raise _bad_address(address, f"no connection can be made there ({error})") from None
    with probe:
        if scheme == "tcp":
            _probe_greeting(probe, address, timeout)


def _probe_greeting(probe: socket.socket, address: str, timeout: float) -> None:
    """UsageError unless the connected ``probe`` receives what a Dask scheduler sends first:
    one message whose 8-byte little-endian length is small."""
    greeting = _receive(probe, timeout)
    if greeting is None:  # silent: a Dask scheduler would have greeted; is it a web server?
        try:
            probe.sendall(b"HEAD / HTTP/1.0\r\n\r\n")
        except OSError:
            reply = b""
        else:
            reply = _receive(probe, min(HTTP_PROBE_TIMEOUT, timeout)) or b""
        if reply.startswith(b"HTTP/"):
            raise _bad_address(address, _HTTP_FOUND)
        raise _bad_address(
            address,
            "accepts connections but does not answer as a Dask scheduler (nothing came back "
            f"within {CONNECT_TIMEOUT})",
        )
    if greeting.startswith(b"HTTP/"):
        raise _bad_address(address, _HTTP_FOUND)
    if not greeting:
        raise _bad_address(
            address, "accepts connections but closes them without answering as a Dask scheduler"
        )
    if len(greeting) >= 8 and 8 <= struct.unpack("<Q", greeting[:8])[0] <= _GREETING_MOST:
        return
    raise _bad_address(
        address,
        f"accepts connections but does not answer as a Dask scheduler (it sent {greeting[:16]!r})",
    )


_HTTP_FOUND = (
    "an HTTP server answers there, not a Dask scheduler (a scheduler's dashboard? the "
    "scheduler itself listens on its own port, 8786 by default)"
)


def _receive(probe: socket.socket, timeout: float) -> bytes | None:
    """What ``probe`` receives first (up to 64 bytes; ``b""`` if the peer closed), None if
    nothing within ``timeout`` seconds."""
    probe.settimeout(timeout)
    try:
        return probe.recv(64)
    except TimeoutError:
        return None
    except OSError:  # reset by the peer
        return b""


def _connect(distributed, address: str):
    """``distributed.Client`` on ``address``, or a UsageError (and no client left behind to
    time out in its ``__del__`` when the process ends)."""
    client = distributed.Client.__new__(distributed.Client)
    try:
        client.__init__(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    # OSError, TimeoutError, ValueError; a MemoryError from a peer that is not Dask
    except Exception as error:
        _discard(client)
        raise _bad_address(
            address, f"no Dask scheduler answers there ({type(error).__name__}: {error})"
        ) from None
    except BaseException:
        _discard(client)
        raise
    return client


def _discard(client) -> None:
    """Close a client whose connection failed, quietly and at once."""
    try:
        client.close(timeout=1)
    except Exception as error:
        log.debug("--dask: closing the failed client: %s", error)


def check_live_stage(stage: Usd.Stage) -> None:
    """UsageError if a live stage holds anything its files do not: workers open the stage from
    its path, so an anonymous root, unsaved edits or session-layer opinions would not reach
    them (and the output would not be the stage's)."""
    root = stage.GetRootLayer()
    if root.anonymous:
        raise UsageError(
            f"--dask: the stage's root layer {root.identifier} is anonymous (never saved); "
            "Dask workers open the stage from its file: save it first, or run without dask"
        )
    session = stage.GetSessionLayer()
    unsaved = [
        layer.identifier
        for layer in stage.GetUsedLayers()
        if layer.dirty or (layer.anonymous and not (layer == session and layer.empty))
    ]
    if unsaved:
        raise UsageError(
            f"--dask: {', '.join(sorted(unsaved)[:3])} hold(s) edits that are not saved (or "
            "live only in memory); Dask workers open the stage from its files: save them "
            "first (stage.Save()), or run without dask"
        )
    if stage.GetLoadRules() != Usd.StageLoadRules.LoadAll() or (
        stage.GetPopulationMask() != Usd.StagePopulationMask.All()
    ):
        raise UsageError(
            f"--dask: {root.identifier} is open with payloads unloaded or a population mask; "
            "Dask workers open the whole stage from its file: open it whole, or run without dask"
        )


def mesh_pool(run, progress: Progress, open_run, collect_meshes):
    """The pool ``run``'s meshes go to: :class:`DaskMeshes` when ``run.options.dask`` names
    a scheduler, else :class:`LocalMeshes`. ``open_run`` and ``collect_meshes`` (of
    :mod:`usdwear.pipeline.run`) are what a worker opens its own run with."""
    if run.options.dask is None:
        return LocalMeshes(run.options.jobs, progress)
    return DaskMeshes(run, progress, (open_run, collect_meshes))


class LocalMeshes(ThreadPoolExecutor):
    """``jobs`` threads of this process (the default). Progress advances as the run reads
    each result, in task order."""

    def __init__(self, jobs: int, progress: Progress):
        super().__init__(max(1, int(jobs)))
        self.advance = progress.advance


# --- a Dask cluster: the client ---------------------------------------------------------------


class DaskMeshes:
    """The meshes of one run as tasks on the Dask cluster at ``run.options.dask``."""

    def __init__(self, run, progress: Progress, opener):
        self._distributed = distributed = _distributed()
        address = run.options.dask
        if run.source is None:  # live.source_of refuses it first; a Python caller may not
            check_live_stage(run.stage)
        probe_address(address)  # a named usage error, in about CONNECT_TIMEOUT, for a wrong one
        self.client = _connect(distributed, address)
        self.token = uuid.uuid4().hex[:16]
        self.abort = distributed.Event(_abort_name(self.token), client=self.client)
        options = dataclasses.replace(
            run.options,
            # every path absolute: a worker's current folder is not the client's
            output=Path(os.path.abspath(run.overlay)),
            cache_dir=Path(os.path.abspath(run.bake_cache.directory)),
            dask=None,
            jobs=1,
        )
        self._spec = (self.token, os.path.abspath(run.source), options, opener)
        self._progress = progress
        self._futures: list = []
        self._watcher: threading.Thread | None = None
        self._stopped = False
        workers = len(self.client.scheduler_info().get("workers", {}))
        log.info("--dask %s: the meshes go to its %d worker(s)", address, workers)
        if not workers:
            log.warning("--dask %s: no worker is connected yet; the meshes wait for one", address)
        if run.options.jobs != 1:
            log.warning(
                "--jobs %d is ignored with --dask: the cluster's worker threads decide how many "
                "meshes run at once",
                run.options.jobs,
            )

    def submit(self, fn, run, root, task) -> _MeshFuture:
        """``fn(run, root, task)`` (``process_mesh``) on a worker, with the worker's own run."""
        future = self.client.submit(
            _on_worker,
            self._spec,
            fn,
            root.path,
            task.mesh_path,
            key=f"process_mesh-{self.token}-{root.root_id}-{task.mesh_id}",
            retries=0,
        )
        self._futures.append(future)
        return _MeshFuture(self, future, task.mesh_path)

    def advance(self) -> None:
        """Nothing: progress advances as tasks finish, whatever order the run reads them in."""

    def _watch(self) -> None:
        if self._watcher is None:  # once every mesh is submitted (the run reads results then)
            self._watcher = threading.Thread(
                target=self._count_finished, name="usdwear-dask-progress", daemon=True
            )
            self._watcher.start()

    def _count_finished(self) -> None:
        for _ in self._distributed.as_completed(self._futures, loop=self.client.loop):
            if self._stopped:
                return
            self._progress.advance()

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        """As ``ThreadPoolExecutor.shutdown``: ``cancel_futures`` drops the queued tasks and
        stops running ones before their next story; ``wait`` lets the progress catch up and
        disconnects (a worker still writing holds its own activity lock and journal)."""
        if cancel_futures and not self._stopped:
            self._stopped = True
            try:
                self.abort.set()
                self.client.cancel(self._futures)
            except Exception as error:  # the scheduler is gone: nothing runs for us anymore
                log.info("--dask: could not cancel the remaining meshes (%s)", error)
        if wait:
            if self._watcher is not None and not self._stopped:
                self._watcher.join()
            try:
                # the workers drop this run's stage and geometry
                self.client.run(_forget, self.token, on_error="ignore")
            except Exception as error:
                log.info("--dask: workers could not drop the run (%s)", error)
            self.client.close()


class _MeshFuture:
    """The result of one mesh's task, read by the run in task order."""

    def __init__(self, pool: DaskMeshes, future, mesh_path: str):
        self._pool, self._future, self._mesh_path = pool, future, mesh_path

    def result(self):
        self._pool._watch()
        try:
            return self._future.result()
        except self._pool._distributed.KilledWorker as error:
            raise UsdwearError(
                f"<{self._mesh_path}> not processed: every Dask worker that ran it died "
                f"({error}); a worker may run out of memory on this mesh: give the workers more "
                "memory or fewer threads (dask worker ... --nthreads 1)"
            ) from None


# --- a Dask cluster: the worker ---------------------------------------------------------------

#: run token -> (the worker's Run, mesh path -> (root, task)), for the tasks of one run
_RUNS: OrderedDict = OrderedDict()
_RUNS_LOCK = threading.Lock()


def _abort_name(token: str) -> str:
    return f"usdwear-abort-{token}"


class _ClusterAbort:
    """``run.aborted`` on a worker: set once the client set the run's ``distributed.Event``."""

    def __init__(self, name: str):
        self.name = name
        self._set = False

    def is_set(self) -> bool:
        if not self._set:
            from distributed import Event  # only ever on a worker: distributed is there

            self._set = Event(self.name).is_set()
        return self._set

    def set(self) -> None:
        self._set = True


def _worker_run(spec):
    """The worker's own run for the client's run ``token``: the stage opened from its path and
    its meshes collected, once per worker process (the tasks of one run share it)."""
    token, source, options, (open_run, collect_meshes) = spec
    with _RUNS_LOCK:
        if token in _RUNS:
            _RUNS.move_to_end(token)
            return _RUNS[token]
        run = open_run(source, options)
        roots, _ = collect_meshes(run)  # the client reports collect's errors
        run.aborted = _ClusterAbort(_abort_name(token))
        meshes = {task.mesh_path: (root, task) for root in roots for task in root.meshes}
        _RUNS[token] = (run, meshes)
        while len(_RUNS) > KEPT_WORKER_RUNS:
            _RUNS.popitem(last=False)
        return run, meshes


def _forget(token: str) -> None:
    """Drop a finished run's stage and geometry (``client.run`` calls it on every worker)."""
    with _RUNS_LOCK:
        _RUNS.pop(token, None)


def _on_worker(spec, fn, root_path: str, mesh_path: str):
    """One mesh on a worker: ``fn(run, root, task)`` under the folder's shared activity lock,
    with a journal of its own (see the module doc)."""
    try:
        run, meshes = _worker_run(spec)
    except OutputError:
        raise  # the folder is unsafe (a link, a file): the client stops the run
    except UsdwearError as error:  # most often: the worker does not see the client's files
        raise StorageError(
            f"the Dask worker on {socket.gethostname()} cannot open the run ({error}); every "
            f"worker needs {spec[1]}, what it references, its usage maps, the cache and the "
            "texture folder at the same paths as the submitting machine (shared storage)"
        ) from None
    found = meshes.get(mesh_path)
    if found is None or found[0].path != root_path:
        raise InputsChangedError(
            f"<{mesh_path}> not processed: the Dask worker opening {run.source} finds no such "
            "wear mesh; the stage changed on disk during the run: run usdwear process again"
        )
    root, task = found
    active = folder.ActiveRun(run.real_folder)  # no sweep while this task writes
    journal = folder.Journal(run.real_folder)  # before the first texture: a kill is swept
    try:
        return fn(dataclasses.replace(run, journal=journal), root, task)
    finally:
        journal.close()
        active.close()
