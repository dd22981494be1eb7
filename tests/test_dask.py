"""``process --dask ADDRESS`` (issue 14, part 4): the meshes on a Dask distributed cluster give
the bytes of a local run, errors are reported as a local run reports them, and what cannot go
to a cluster is a named usage error.

The clusters are real ``distributed.LocalCluster`` s started in the test process: threads (the
light one, shared by the module) and worker processes (what ``dask worker`` starts), never a
fake of Dask or of USD. ``benchmarks/dask_check.py`` starts them from the command line.
"""

from __future__ import annotations

import contextlib
import http.server
import logging
import re
import shutil
import socket
import sys
import threading

import distributed  # the [test] extra installs it: no skip, a missing one fails here
import pytest
from pxr import Sdf, Usd, UsdGeom
from stages import write_floor_and_block

from usdwear.cli import main
from usdwear.errors import OutputError, StorageError, UsageError
from usdwear.output import folder as output_folder
from usdwear.pipeline import ProcessOptions, process, scaleout
from usdwear.progress import Progress
from usdwear.schema import settings

FAST = dict(ao_rays=4, resolution=64)
FAST_FLAGS = ["--rays", "4", "--resolution", "64"]


def _cluster(processes: bool):
    # the scheduler's HTTP server (it starts one even without a dashboard) on a free port: the
    # default 8787 may be taken by another cluster (the module's own), which warns; worker
    # logs kept to errors
    return distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=processes,
        dashboard_address=":0",
        silence_logs=logging.CRITICAL,
    )


@pytest.fixture(scope="module")
def cluster():
    with _cluster(processes=False) as running:
        yield running


def _output(folder) -> dict[str, bytes]:
    """Relative name -> bytes of the overlay and of every file in the texture folder (the
    caches aside: they are the runs' business, not their output)."""
    files = {"shot.wear.usda": (folder / "shot.wear.usda").read_bytes()}
    textures = folder / "shot_wear"
    for path in sorted(textures.rglob("*")):
        relative = path.relative_to(textures)
        if path.is_file() and relative.parts[0] != ".cache":
            files[f"shot_wear/{relative.as_posix()}"] = path.read_bytes()
    return files


def _two_copies(tmp_path):
    local = write_floor_and_block(tmp_path / "local")
    remote = tmp_path / "remote"
    shutil.copytree(local.parent, remote)
    return local, remote / local.name


def _journals(shot) -> list:
    return list((shot.parent / "shot_wear").glob(f"{output_folder.JOURNAL_PREFIX}*"))


class _Counted(Progress):
    def advance(self, steps: int = 1) -> None:
        super().advance(steps)
        self.most = max(getattr(self, "most", 0), self.done)


def test_a_cluster_run_gives_the_bytes_of_a_local_run(cluster, tmp_path):
    local, remote = _two_copies(tmp_path)
    ran_here = process(local, ProcessOptions(**FAST))
    progress = _Counted()
    ran_there = process(remote, ProcessOptions(dask=cluster.scheduler_address, **FAST), progress)
    assert ran_there.errors == [] and ran_there.overlay_written
    assert ran_there.textures_written == ran_here.textures_written == 16
    assert ran_there.bakes_computed == 2
    # the stories' records, in the same order
    assert [r.__dict__ for r in ran_there.results] == [r.__dict__ for r in ran_here.results]
    ours, theirs = _output(local.parent), _output(remote.parent)
    assert sorted(theirs) == sorted(ours)
    assert [name for name in ours if ours[name] != theirs[name]] == []
    assert progress.done == progress.total == 2
    assert _journals(remote) == []  # every worker's journal swept at the end of the run

    # a warm run on the cluster writes nothing and keeps the bytes
    again = process(remote, ProcessOptions(dask=cluster.scheduler_address, **FAST))
    assert again.textures_written == 0 and again.textures_skipped == 16
    assert _output(remote.parent) == theirs


def test_a_failing_mesh_is_reported_as_a_local_run_reports_it(cluster, tmp_path):
    local, remote = _two_copies(tmp_path)
    for shot in (local, remote):  # the block's own usage map is missing: its stories fail
        stage = Usd.Stage.Open(str(shot))
        block = stage.GetPrimAtPath("/Asset/Block")
        block.CreateAttribute("wear:usageMap", Sdf.ValueTypeNames.Asset).Set("./maps/gone.png")
        stage.Save()
    address = cluster.scheduler_address

    # all or nothing by default: no overlay, this run's textures swept
    here = process(local, ProcessOptions(**FAST))
    there = process(remote, ProcessOptions(dask=address, **FAST))
    assert there.errors == [e.replace("/local/", "/remote/") for e in here.errors]
    assert len(there.errors) == 1 and there.errors[0].startswith("</Asset/Block> wear:usageMap")
    assert not there.overlay_written and not (remote.parent / "shot.wear.usda").exists()
    assert not list((remote.parent / "shot_wear").rglob("*.png"))
    assert _journals(remote) == []

    # --keep-going authors the floor, byte for byte as locally
    here = process(local, ProcessOptions(keep_going=True, **FAST))
    there = process(remote, ProcessOptions(dask=address, keep_going=True, **FAST))
    assert there.errors == [e.replace("/local/", "/remote/") for e in here.errors]
    assert there.overlay_written
    assert _output(remote.parent) == _output(local.parent)


def test_the_command_line_on_worker_processes(tmp_path, capsys, caplog):
    local, remote = _two_copies(tmp_path)
    assert main(["process", str(local), *FAST_FLAGS]) == 0
    with _cluster(processes=True) as workers:  # the workers are processes of their own
        flags = ["--dask", workers.scheduler_address, "--jobs", "3"]
        with caplog.at_level(logging.WARNING, logger="usdwear"):
            assert main(["process", str(remote), *FAST_FLAGS, *flags]) == 0
    assert "--jobs 3 is ignored with --dask" in caplog.text
    assert "16 textures written" in capsys.readouterr().out
    assert _output(remote.parent) == _output(local.parent)


def test_without_distributed_it_is_a_usage_error_naming_the_extra(tmp_path, monkeypatch, capsys):
    shot = write_floor_and_block(tmp_path)
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    with pytest.raises(UsageError, match=r'pip install "usdwear\[dask\]"'):
        process(shot, ProcessOptions(dask="tcp://127.0.0.1:8786", **FAST))
    assert main(["process", str(shot), "--dask", "tcp://127.0.0.1:8786"]) == 2
    assert "usdwear[dask]" in capsys.readouterr().err
    assert not (tmp_path / "shot.wear.usda").exists()


def test_an_address_no_scheduler_answers_is_a_usage_error(tmp_path, monkeypatch):
    shot = write_floor_and_block(tmp_path)
    monkeypatch.setattr(scaleout, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(UsageError, match="nothing listens there.*dask scheduler"):
        process(shot, ProcessOptions(dask=f"tcp://127.0.0.1:{_free_port()}", **FAST))
    assert not (tmp_path / "shot.wear.usda").exists()
    with pytest.raises(UsageError, match="ProcessOptions.dask = 8786"):
        process(shot, ProcessOptions(dask=8786))


def _free_port() -> int:
    """A loopback port nothing listens on (bound, then released)."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextlib.contextmanager
def _silent_server():
    """tcp://127.0.0.1:PORT of a server that accepts connections and never writes a byte."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen(8)
    held = []

    def accept():
        while True:
            try:
                held.append(listener.accept()[0])
            except OSError:  # closed: the test is over
                return

    thread = threading.Thread(target=accept, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{listener.getsockname()[1]}"
    finally:
        listener.close()
        for connection in held:
            connection.close()
        thread.join(5)


class _QuietHandler(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


@contextlib.contextmanager
def _http_server():
    """tcp://127.0.0.1:PORT of a web server (what a scheduler's dashboard port holds)."""
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), _QuietHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.server_address[1]}"
    finally:
        server.shutdown()
        server.server_close()
        thread.join(5)


@pytest.mark.parametrize(
    ("server", "found"),
    [
        (_silent_server, "accepts connections but does not answer as a Dask scheduler"),
        (_http_server, "an HTTP server answers there"),
        (None, "nothing listens there"),
    ],
    ids=["silent", "http", "nothing"],
)
def test_what_answers_at_a_wrong_address_is_named(tmp_path, monkeypatch, capsys, server, found):
    shot = write_floor_and_block(tmp_path)
    source = shot.read_bytes()
    monkeypatch.setattr(scaleout, "CONNECT_TIMEOUT", "1s")
    with contextlib.ExitStack() as stack:
        address = stack.enter_context(server()) if server else f"tcp://127.0.0.1:{_free_port()}"
        with pytest.raises(UsageError, match=re.escape(f"--dask {address}: {found}")):
            process(shot, ProcessOptions(dask=address, **FAST))
        assert main(["process", str(shot), *FAST_FLAGS, "--dask", address]) == 2
    err = capsys.readouterr().err
    assert f"--dask {address}: {found}" in err and "Traceback" not in err
    assert not (tmp_path / "shot.wear.usda").exists() and shot.read_bytes() == source
    assert not list((tmp_path / "shot_wear").rglob("*.png"))


@pytest.mark.parametrize(
    ("address", "found"),
    [
        (
            "http://127.0.0.1:8787",
            "not a Dask address: the scheme must be tcp://, tls://, inproc://",
        ),
        ("tcp://127.0.0.1:99999", "not a Dask address: tcp:// needs HOST:PORT"),
        ("tcp://", "not a Dask address: tcp:// needs HOST:PORT"),
        ("not an address", "not a Dask address: tcp:// needs HOST:PORT"),
        ("127.0.0.1", "not a Dask address: tcp:// needs HOST:PORT"),
    ],
)
def test_what_is_not_a_dask_address_is_named_before_any_connection(
    tmp_path, capsys, address, found
):
    shot = write_floor_and_block(tmp_path)
    with pytest.raises(UsageError, match=re.escape(f"--dask {address}: {found}")):
        process(shot, ProcessOptions(dask=address, **FAST))
    assert main(["process", str(shot), "--dask", address]) == 2
    err = capsys.readouterr().err
    assert found in err and "Traceback" not in err
    assert not (tmp_path / "shot.wear.usda").exists()


def test_a_real_scheduler_passes_the_probe():
    # over TCP, as a farm's (the module's cluster is in-process: inproc://, never probed)
    with distributed.LocalCluster(
        n_workers=0,
        processes=False,
        protocol="tcp",
        dashboard_address=":0",
        silence_logs=logging.CRITICAL,
    ) as running:
        assert running.scheduler_address.startswith("tcp://127.0.0.1:")
        scaleout.probe_address(running.scheduler_address)  # no error: it greets as Dask does


def test_a_live_stage_must_be_saved_to_go_to_a_cluster(tmp_path):
    address = "tcp://127.0.0.1:8786"  # refused before any connection
    in_memory = Usd.Stage.CreateInMemory()
    with pytest.raises(UsageError, match="anonymous .* Dask workers open the stage from its"):
        process(in_memory, ProcessOptions(output=tmp_path / "x.wear.usda", dask=address))
    shot = write_floor_and_block(tmp_path)
    stage = Usd.Stage.Open(str(shot))
    stage.GetPrimAtPath("/Asset").CreateAttribute("note", Sdf.ValueTypeNames.String).Set("x")
    with pytest.raises(UsageError, match=r"shot\.usda hold\(s\) edits that are not saved"):
        process(stage, ProcessOptions(dask=address))
    stage.Save()
    stage.GetSessionLayer().defaultPrim = "Asset"  # an opinion only in memory
    with pytest.raises(UsageError, match="not saved"):
        process(stage, ProcessOptions(dask=address))
    assert not (tmp_path / "shot.wear.usda").exists()


def test_a_saved_live_stage_goes_to_the_cluster(cluster, tmp_path):
    local, remote = _two_copies(tmp_path)
    process(local, ProcessOptions(**FAST))
    stage = Usd.Stage.Open(str(remote))
    result = process(stage, ProcessOptions(dask=cluster.scheduler_address, **FAST))
    assert result.errors == [] and result.overlay_written
    assert _output(remote.parent) == _output(local.parent)


def test_dask_is_in_process_help(capsys):
    with pytest.raises(SystemExit):
        main(["process", "--help"])
    out = " ".join(capsys.readouterr().out.split())
    assert "--dask ADDRESS" in out and "ignored with --dask" in out
    assert 'pip install "usdwear[dask]"' in out


def test_an_unsafe_texture_folder_stops_the_cluster_run_as_a_local_one(cluster, tmp_path):
    shot = write_floor_and_block(tmp_path)
    outside = tmp_path / "outside"
    outside.mkdir()
    (shot.parent / "shot_wear").mkdir()
    (shot.parent / "shot_wear" / "Asset").symlink_to(outside, target_is_directory=True)
    # raised on a worker, raised again here: the run stops (queued meshes cancelled, running
    # ones told through the run's distributed.Event), nothing is authored
    with pytest.raises(OutputError, match="symbolic link"):
        process(shot, ProcessOptions(dask=cluster.scheduler_address, **FAST))
    assert list(outside.iterdir()) == []
    assert not shot.with_name("shot.wear.usda").exists()


def test_a_killed_writers_temp_file_beside_a_kept_texture_is_swept(tmp_path):
    # what a worker killed while writing a texture that its retry then wrote leaves behind:
    # the journal names the texture, the overlay keeps it, its temp file must still go
    shot = write_floor_and_block(tmp_path)
    first = process(shot, ProcessOptions(**FAST))
    kept = first.results[0].textures["baseColor"]  # shot_wear/Asset/<story>/<name>.png
    relative = kept.split("/", 1)[1]
    textures = tmp_path / "shot_wear"
    stem, suffix = relative.rsplit("/", 1)[1].rsplit(".", 1)
    temp = textures / relative.rsplit("/", 1)[0] / f".{stem}.tmp-4242-4343.{suffix}"
    temp.write_bytes(b"half a png")
    (
        textures / f"{output_folder.JOURNAL_PREFIX}worker-4242-1{output_folder.JOURNAL_SUFFIX}"
    ).write_text(relative + "\n")
    again = process(shot, ProcessOptions(**FAST))
    assert again.textures_written == 0 and again.files_removed == 1
    assert not temp.exists() and (tmp_path / kept).is_file()
    assert _journals(shot) == []


def test_a_worker_that_cannot_see_the_stage_names_shared_storage(cluster, tmp_path):
    shot = write_floor_and_block(tmp_path)
    stage = Usd.Stage.Open(str(shot))  # saved and whole: it may go to the cluster
    moved = shot.with_name("elsewhere.usda")
    shot.rename(moved)  # the workers open the path, which no longer holds the stage
    # the storage, not a mesh: the run stops at the first worker's report (exit 3)
    with pytest.raises(StorageError, match=r"same paths as the submitting machine \(shared"):
        process(stage, ProcessOptions(dask=cluster.scheduler_address, **FAST))
    assert StorageError.exit_code == 3
    assert not shot.with_name("shot.wear.usda").exists()


def _aborted(name: str) -> bool:
    return scaleout._ClusterAbort(name).is_set()


def test_a_task_sees_its_run_aborted_through_the_schedulers_event(cluster):
    # what process_mesh on a worker checks before each story (run.aborted)
    name = scaleout._abort_name("test-token")
    with distributed.Client(cluster.scheduler_address, set_as_default=False) as client:
        assert client.submit(_aborted, name, pure=False).result() is False
        distributed.Event(name, client=client).set()
        assert client.submit(_aborted, name, pure=False).result() is True
        distributed.Event(name, client=client).clear()


def test_automatic_uvs_on_the_cluster_are_the_bytes_of_a_local_run(cluster, tmp_path):
    # the block has no UVs and is targeted: it gets an xatlas unwrap; the workers bake with the
    # unwrap the client made (the shared cache) and the client authors primvars:wear:st
    local, remote = _two_copies(tmp_path)
    for shot in (local, remote):
        stage = Usd.Stage.Open(str(shot))
        block = stage.GetPrimAtPath("/Asset/Block")
        UsdGeom.PrimvarsAPI(block).RemovePrimvar("st")
        settings.apply_wear(block)
        stage.Save()
    ran_here = process(local, ProcessOptions(**FAST))
    ran_there = process(remote, ProcessOptions(dask=cluster.scheduler_address, **FAST))
    assert ran_here.errors == [] and ran_there.errors == [] and ran_there.overlay_written
    assert (
        [w for w in ran_there.warnings if "WearAutoUV" in w]
        == [w for w in ran_here.warnings if "WearAutoUV" in w]
        != []
    )
    assert [r.__dict__ for r in ran_there.results] == [r.__dict__ for r in ran_here.results]
    ours, theirs = _output(local.parent), _output(remote.parent)
    assert sorted(theirs) == sorted(ours)
    assert [name for name in ours if ours[name] != theirs[name]] == []
    overlay = Usd.Stage.Open(str(remote.with_name("shot.wear.usda")))
    block = overlay.GetPrimAtPath("/Asset/Block")
    assert UsdGeom.PrimvarsAPI(block).GetPrimvar("wear:st").HasAuthoredValue()
