"""The one error family of usdwear.

Every message names where the problem is (prim, attribute, file), the value received and what
to do, on one line: ``</Garage/Stairs> wear:minUsage = 1.4: must be in [0, 1]``.
"""

from __future__ import annotations

#: exit codes of every ``usdwear`` command (a farm retries 3, fixes the job on 2, looks at 1)
EXIT_OK = 0
#: content problems: validate findings, a mesh or stage that cannot be processed as authored
EXIT_CONTENT = 1
#: usage errors: bad flags, values out of range, paths given that name nothing usable
EXIT_USAGE = 2
#: environment and tool failures: I/O, permissions, a full disk, a lock held by another run,
#: USD's own runtime errors, a Dask worker that cannot see the run's storage
EXIT_ENVIRONMENT = 3
#: Ctrl-C (SIGINT); SIGTERM and SIGHUP end a run the same way with 128 + their number
EXIT_INTERRUPTED = 130


class UsdwearError(Exception):
    """Base of every error usdwear raises on purpose. The CLI prints it as one line and exits
    with its ``exit_code`` (:data:`EXIT_CONTENT` unless the kind says otherwise)."""

    #: exit code the CLI returns for this kind of error
    exit_code = EXIT_CONTENT

    def __reduce__(self):
        # subclasses build their message from several arguments (GeometryError(prim, code,
        # message)) but keep only the message in ``args``: rebuild from the message and the
        # attributes, so an error pickled by another process (a Dask worker) unpickles
        return _rebuild, (type(self), self.args, self.__dict__)


def _rebuild(cls, args, attributes):
    error = cls.__new__(cls)
    Exception.__init__(error, *args)
    error.__dict__.update(attributes)
    return error


class EnvironmentFailure(UsdwearError):
    """The machine, the file system or USD itself failed, not the content or the command
    (exit 3: worth running again once the environment is fixed)."""

    exit_code = EXIT_ENVIRONMENT


class SchemaRegistrationError(EnvironmentFailure):
    """The WearAPI schemas could not be registered with USD's plugin system (exit 3)."""


class StageError(UsdwearError):
    """A stage could not be opened or is not usable at all: a path that names no stage file
    or prim (exit 2); :class:`BrokenStageError` and :class:`StorageError` are the other kinds."""

    exit_code = EXIT_USAGE


class BrokenStageError(StageError):
    """A stage file exists but USD cannot open it (a syntax error, a truncated crate): the
    content is broken (exit 1)."""

    exit_code = EXIT_CONTENT


class StorageError(StageError, EnvironmentFailure):
    """A layer, a lock or a package could not be written or read back (a full disk, a refused
    write), or a Dask worker cannot see the run's files: the storage failed (exit 3)."""

    exit_code = EXIT_ENVIRONMENT


class SettingError(UsdwearError):
    """A wear setting is out of range or of the wrong kind.

    Attributes are kept so reports can be machine-readable.
    """

    def __init__(self, prim_path: str, attribute: str, value, requirement: str):
        self.prim_path = str(prim_path)
        self.attribute = attribute
        self.value = value
        self.requirement = requirement
        super().__init__(f"<{self.prim_path}> {attribute} = {value!r}: {requirement}")


class StoryNameError(UsdwearError):
    """A story name cannot be used (not an identifier, reserved, or unsafe as a file name)."""


class GeometryError(UsdwearError):
    """A mesh cannot be baked as it is (missing UVs, degenerate, NaN points, ...).

    ``code`` is a stable identifier (e.g. ``WearMissingUVs``) shared with ``usdwear validate``.
    ``unusable_uvs``: the mesh is fine but its UVs cannot address a single-tile wear texture
    (none, tiling outside 0-1, no area): a helper mesh of a whole scene is skipped for it
    (:mod:`usdwear.schema.targets`) unless it is targeted.
    """

    def __init__(self, prim_path: str, code: str, message: str, *, unusable_uvs: bool = False):
        self.prim_path = str(prim_path)
        self.code = code
        self.unusable_uvs = unusable_uvs
        super().__init__(f"<{self.prim_path}> {code}: {message}")


class UsageInputError(UsdwearError):
    """An array or parameter handed to a kernel (noise, ops, wear, materials, look) is not
    usable.

    The pipeline validates settings first (with the prim path); this error names the kernel
    argument (or look field), the value received and what is required.
    """

    def __init__(self, argument: str, value, requirement: str):
        self.argument = argument
        self.value = value
        self.requirement = requirement
        super().__init__(f"{argument} = {value!r}: {requirement}")


class UsageMapError(UsdwearError):
    """A usage map is missing, unreadable or of an unsupported kind."""


class AssetError(UsdwearError):
    """An asset (a file, a file inside a package, a resolver's asset) cannot be read."""


class TextureError(UsdwearError):
    """An image could not be read or written."""


class TextureWriteError(TextureError, EnvironmentFailure):
    """A texture written does not flush or read back whole (a full disk, a failing device):
    the storage failed, not the content (exit 3)."""

    exit_code = EXIT_ENVIRONMENT


class UsageError(UsdwearError):
    """The command was asked for something that cannot be done as asked (exit code 2)."""

    exit_code = EXIT_USAGE


class OutputError(UsdwearError):
    """The output cannot be written safely where it goes: a symbolic link or a file inside the
    texture folder, a folder where the overlay goes, a cache folder that is a file (exit 2)."""

    exit_code = EXIT_USAGE


class InputsChangedError(UsdwearError):
    """The stage's files changed while a run was processing them: its output would be stale,
    so nothing was authored (exit 1; run again)."""


class UnresolvedDependencyError(StageError):
    """Layers or prims the stage names (sublayers, references, payloads) do not resolve, so the
    composed stage silently lacks them (exit 1, as ``usdwear validate`` fails on them).

    ``dependencies`` lists them (:class:`usdwear.usd.stage_io.UnresolvedDependency`).
    """

    exit_code = EXIT_CONTENT

    def __init__(self, message: str, dependencies=()):
        super().__init__(message)
        self.dependencies = tuple(dependencies)


class LayerBusyError(EnvironmentFailure):
    """Another usdwear run (``apply``, ``traffic``) held the lock of the layer this run edits
    for longer than the run may wait (``USDWEAR_LOCK_WAIT`` seconds): nothing was written
    (exit 3; run again once the other run is done)."""


class RunCancelled(UsdwearError):
    """A host asked the run to stop (:meth:`usdwear.progress.Progress.cancel`): it stopped at
    its next progress report, removed what it had written and authored nothing (exit 130)."""

    exit_code = EXIT_INTERRUPTED
