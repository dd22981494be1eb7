"""``usdwear package``: one ``.usdz`` holding an overlay, its textures and its source.

The overlay ``process`` wrote sublayers the source and names its textures with ``./``
paths; ``UsdUtils.CreateNewUsdzPackage`` follows every layer and asset the overlay composes
(sublayers, references, payloads, textures, usage maps), copies them into the package and
re-writes their paths to point inside it. The package is written under a temporary name in
the destination folder, flushed and read back entry by entry (a full disk must fail it), and
renamed into place only when complete, so a failed run leaves
no half-written package and an older one stays as it was.

usdz readers take PNG and JPEG textures (EXR in recent ones, ``.tx`` in none), so only an
overlay processed with PNG textures is packaged.
"""

from __future__ import annotations

import logging
import os
import zipfile
from dataclasses import dataclass
from pathlib import Path

from pxr import Ar, Sdf, Tf, UsdUtils

from usdwear.errors import (
    BrokenStageError,
    StageError,
    StorageError,
    UnresolvedDependencyError,
    UsageError,
)
from usdwear.files.atomic import free_space, fsync_file, os_error_reason
from usdwear.output import contract
from usdwear.usd.stage_io import tf_error_reason

log = logging.getLogger(__name__)

#: texture file extensions a delivered package may hold
PACKAGE_TEXTURES = (".png",)


@dataclass(frozen=True)
class Delivery:
    """What :func:`package_overlay` wrote: the package and how many layers and assets it holds."""

    path: Path
    layers: int
    assets: int


def _outer(path: str) -> str:
    while Ar.IsPackageRelativePath(path):
        path = Ar.SplitPackageRelativePathOuter(path)[0]
    return os.path.realpath(path)


def _dependencies(overlay: Path) -> tuple[list[Sdf.Layer], list[str], list[str]]:
    """(layers, assets, unresolved paths) the overlay composes, USD's warnings kept quiet
    (the unresolved ones are reported by name)."""
    diagnostics = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        layers, assets, unresolved = UsdUtils.ComputeAllDependencies(str(overlay))
    except Tf.ErrorException as error:
        raise BrokenStageError(f"{overlay}: cannot be read ({tf_error_reason(error)})") from None
    finally:
        for diagnostic in diagnostics.TakeUncoalescedDiagnostics():
            log.debug("while listing the overlay's files: %s", diagnostic.commentary)
        del diagnostics
    return list(layers), [str(a) for a in assets], [str(u) for u in unresolved]


def _inputs(layers, assets) -> dict[str, str]:
    """realpath -> what it is, of every file the package would be made from."""
    found = {}
    for layer in layers:
        if layer.realPath:
            found.setdefault(_outer(layer.realPath), f"the layer {layer.identifier}")
    for asset in assets:
        found.setdefault(_outer(asset), f"the asset {asset}")
    return found


def check_output(overlay: Path, output: Path, layers, assets) -> None:
    """UsageError unless ``output`` is a ``.usdz`` name that is none of the package's inputs
    (the overlay, the source, a sublayer, a texture, a usage map)."""
    target = os.path.realpath(output)
    what = _inputs(layers, assets).get(target)
    if target == os.path.realpath(overlay):
        what = "the overlay itself"
    if what:
        raise UsageError(
            f"-o {output}: is an input of the package ({what}); writing it would destroy "
            "what is being packaged: pick a new file name"
        )
    if output.suffix.lower() != ".usdz":
        raise UsageError(f"-o {output}: a package is a .usdz file: name it {output.stem}.usdz")
    if output.is_dir():
        raise UsageError(f"-o {output}: is a folder; name the .usdz file to write")


def _check_textures(overlay: Path, assets) -> None:
    folder = os.path.realpath(contract.texture_folder(overlay))
    for asset in assets:
        path = _outer(asset)
        inside = os.path.dirname(path).startswith(folder + os.sep)
        if inside and contract.TEXTURE_NAME.match(os.path.basename(path)):
            if os.path.splitext(path)[1].lower() not in PACKAGE_TEXTURES:
                raise UsageError(
                    f"{overlay}: its textures are {os.path.splitext(path)[1]} ({asset}); a "
                    "usdz delivery holds PNG textures: run usdwear process with --format png "
                    "(the default), then package again"
                )


def _check_complete(temp: Path, output: Path) -> None:
    """Flush the package and read every entry back (each one's CRC): USD may report success
    on a full disk with a short zip. StageError naming ``output`` if it is not whole."""
    fsync_file(temp)
    try:
        with zipfile.ZipFile(temp) as package:
            broken = package.testzip()
            names = package.namelist()
    except (zipfile.BadZipFile, EOFError, ValueError) as error:
        broken, names = str(error) or "not a zip archive", []
    if broken is None and not names:
        broken = "no layer in it"
    if broken is not None:
        raise StorageError(
            f"-o {output}: the package written does not read back whole ({broken}); "
            f"{free_space(output.parent)}: "
            "free space (or write elsewhere) and package again"
        )


def package_overlay(overlay: str | os.PathLike, output: str | os.PathLike) -> Delivery:
    """Write ``output`` (a ``.usdz``): ``overlay``, its textures and the source it sublayers.

    Raises
    ------
    StageError
        ``overlay`` is no readable layer (exit 2).
    UsageError
        ``output`` is not a ``.usdz`` name or is one of the package's inputs, or the
        textures are not PNG (exit 2).
    UnresolvedDependencyError
        A layer or asset the overlay composes does not resolve (exit 1): the package would
        lack it. Nothing is written.
    """
    overlay, output = Path(overlay), Path(output)
    if not overlay.is_file():
        raise StageError(f"{overlay}: no such layer file; name the overlay process wrote")
    layers, assets, unresolved = _dependencies(overlay)
    check_output(overlay, output, layers, assets)
    _check_textures(overlay, assets)
    if unresolved:
        raise UnresolvedDependencyError(
            f"{overlay}: {len(unresolved)} path(s) it names do not resolve, so the package "
            f"would lack them: {', '.join(unresolved[:5])}; fix them, or run usdwear process "
            "again",
        )
    output.parent.mkdir(parents=True, exist_ok=True)
    temp = output.with_name(f".{output.stem}.tmp-{os.getpid()}.usdz")
    diagnostics = UsdUtils.CoalescingDiagnosticDelegate()
    try:
        written = UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(overlay)), str(temp))
        problems = [d.commentary for d in diagnostics.TakeUncoalescedDiagnostics()]
        if not written or not temp.is_file():
            why = "; ".join(problems[-3:]) or "UsdUtils.CreateNewUsdzPackage failed"
            raise StorageError(f"{overlay}: cannot be packaged ({why})")
        for problem in problems:
            log.warning("while packaging %s: %s", overlay, problem)
        _check_complete(temp, output)
        os.replace(temp, output)
    except Tf.ErrorException as error:
        raise StorageError(f"{overlay}: cannot be packaged ({tf_error_reason(error)})") from None
    except OSError as error:
        reason = os_error_reason(error, output.parent)
        raise StorageError(f"-o {output}: the package could not be written ({reason})") from None
    finally:
        del diagnostics
        temp.unlink(missing_ok=True)
    return Delivery(output, len(layers), len(assets))
