"""numba, imported and used only when a compiled loop is first needed, and never a failure.

``usdwear.kernels.noise_compiled``, ``usdwear.bake.uv_raster_compiled`` and
``usdwear.wear.relief_compiled`` each build their loops through a :class:`Compiled`: on the
first call it imports numba and compiles (or loads numba's on-disk cache); if that fails (no
numba, a numba built for another numpy, no writable cache folder) it logs one warning and
answers None from then on, and the caller runs its numpy reference (the same bytes).
"""

from __future__ import annotations

import importlib.util
import logging
import threading

log = logging.getLogger(__name__)

#: whether numba can be found here (it is a dependency; importing it may still fail)
FOUND = importlib.util.find_spec("numba") is not None


class Compiled:
    """The loops ``build(numba, cache=...)`` returns, made once per process; None when numba
    fails."""

    def __init__(self, name: str, build):
        self.name = name
        self._build = build
        self._lock = threading.Lock()
        self._done = False
        self._kernels = None

    def _built(self, numba):
        """``build(numba, cache=True)``; where numba has no writable cache folder (a read-only
        install, a farm node's read-only home) ``cache=False``: compiled in every process."""
        try:
            return self._build(numba, cache=True)
        except RuntimeError as error:
            if "cache" not in str(error).lower() and "locator" not in str(error).lower():
                raise
            log.info(
                "%s: numba has no writable cache (%s): compiling in this process", self.name, error
            )
            return self._build(numba, cache=False)

    def get(self):
        """The built loops, or None (numba missing or failing: warned once)."""
        if self._done:
            return self._kernels
        with self._lock:
            if not self._done:
                try:
                    if not FOUND:
                        raise ImportError("numba is not installed")
                    import numba

                    self._kernels = self._built(numba)
                except Exception as error:  # noqa: BLE001 - any failure: the numpy reference
                    log.warning(
                        "%s: the compiled loops are not available (%s: %s); running the numpy "
                        "reference (the same bytes, slower): pip install numba",
                        self.name,
                        type(error).__name__,
                        error,
                    )
                    self._kernels = None
                self._done = True
        return self._kernels
