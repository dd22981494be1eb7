"""usdwear: usage-based wear for OpenUSD pipelines.

Importing this package registers the codeless ``WearAPI`` and ``WearStoryAPI`` schemas with
USD. Import it before any stage is opened, or set ``PXR_PLUGINPATH_NAME`` to the folder
``usdwear plugin-path`` prints; imported too late (a DCC that opened a stage first), it warns
with exactly that and never raises.

The public API (everything else is private):

- :func:`process` (``usdwear process``): a path or a live ``Usd.Stage`` and
  :class:`ProcessOptions` in, a :class:`ProcessResult` out;
- :func:`apply_wear` (``usdwear apply``): author WearAPI and a story on a live stage;
- :func:`validate_stage`, :func:`validate_file` (``usdwear validate``): findings.

They load on first use, so ``import usdwear`` stays cheap.

It imports on Linux, macOS and Windows: what is POSIX-only (``os.pread``, ``O_NOFOLLOW``,
``SIGHUP``, ``statvfs``) has a fallback where the platform lacks it (docs/hosts.md, "Windows").
Linux and macOS are tested; Windows only through a test that takes those names away on Linux.
"""

from __future__ import annotations

import importlib

from usdwear import startup as _startup
from usdwear.version import __version__

with _startup.held():  # a signal inside pxr's set-up would leave it half made
    from usdwear.schema import usd_build as _usd_build

    _usd_build.require_usd()  # no pxr, or one too old: one line saying what to install
    from usdwear import schema as _schema

    _schema.register()

#: public name -> module that defines it (loaded on first access, PEP 562)
_PUBLIC = {
    "process": "usdwear.pipeline.run",
    "ProcessOptions": "usdwear.pipeline.tasks",
    "ProcessResult": "usdwear.pipeline.results",
    "apply_wear": "usdwear.schema.apply",
    "validate_stage": "usdwear.validate",
    "validate_file": "usdwear.validate",
}

__all__ = ["__version__", *_PUBLIC]


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'usdwear' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_PUBLIC))
