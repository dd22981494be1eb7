"""Which USD usdwear runs on: the ``pxr`` of usd-core or the host's own (Blender, Houdini,
Maya, a studio build, installed with ``--no-deps``: docs/hosts.md).

:func:`require_usd` runs first on ``import usdwear``, so a Python without ``pxr`` or with one
too old fails with one line that says what to install instead of a traceback from deep inside.
"""

from __future__ import annotations

#: the oldest USD usdwear runs on, usd-core's floor in pyproject.toml: validate registers
#: its rules with UsdValidation's RegisterStageValidator and reads Sdf.AssetPath's
#: evaluatedPath, both new in 25.05 (Blender 4.5's USD 25.02 has neither: docs/hosts.md)
MINIMUM_USD = (0, 25, 5)


def _version_text(version: tuple[int, ...]) -> str:
    return f"{version[1]}.{version[2]:02d}"


def require_usd() -> None:
    """Import ``pxr.Usd``; raise ModuleNotFoundError (no ``pxr``) or ImportError (older than
    :data:`MINIMUM_USD`) with one line naming the fix. Any other failure inside the host's
    ``pxr`` (a missing library) is raised as it is."""
    try:
        from pxr import Usd
    except ModuleNotFoundError as error:
        if error.name != "pxr":
            raise
        raise ModuleNotFoundError(
            "usdwear needs OpenUSD's Python module pxr, and this Python has none: "
            "python -m pip install usd-core (or use the Python of a host that ships pxr, "
            "docs/hosts.md)",
            name="pxr",
        ) from None
    version = tuple(Usd.GetVersion())
    if version < MINIMUM_USD:
        raise ImportError(
            f"usdwear needs USD {_version_text(MINIMUM_USD)} or later; the pxr this Python "
            f"imports ({Usd.__file__}) is USD {_version_text(version)}: use a newer host, or "
            "a Python without it and python -m pip install usd-core"
        )
