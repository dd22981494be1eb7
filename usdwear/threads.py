"""How many threads the program runs: the one place that reads thread counts from the environment.

The kernels (:class:`usdwear.raytrace.RayScene`, the bake, the noise) take their thread count
as an argument and never look at the environment; the commands read it here and pass it down.
A thread count never changes a result (every kernel writes fixed chunks into their own
slices), so it is never part of a cache key.

* ``USDWEAR_RAY_THREADS``: ray tracing (bake AO, UV lookup, preview); default: the cores this
  process may run on (:func:`available_cores`).
* ``USDWEAR_NOISE_THREADS``: procedural noise; default: :data:`DEFAULT_NOISE_THREADS`, or
  fewer when fewer cores are available.
"""

from __future__ import annotations

import os

from usdwear.errors import UsageError

RAY_THREADS_ENV = "USDWEAR_RAY_THREADS"
NOISE_THREADS_ENV = "USDWEAR_NOISE_THREADS"
#: noise threads when ``USDWEAR_NOISE_THREADS`` is unset: numpy-bound work gains little beyond
DEFAULT_NOISE_THREADS = 2


def available_cores() -> int:
    """The number of cores this process may run on (>= 1)."""
    # a farm slot or taskset restricts the affinity: count those, not the machine's cores
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return max(1, os.cpu_count() or 1)


def ray_threads_from_environment() -> int:
    """Threads for ray batches: ``$USDWEAR_RAY_THREADS``, else :func:`available_cores`.

    Raises
    ------
    UsageError
        The variable is set but not a whole number >= 1.
    """
    return _threads_from_environment(RAY_THREADS_ENV, available_cores())


def noise_threads_from_environment() -> int:
    """Threads for the noise kernels: ``$USDWEAR_NOISE_THREADS``, else
    ``min(DEFAULT_NOISE_THREADS, available_cores())``.

    Raises
    ------
    UsageError
        The variable is set but not a whole number >= 1.
    """
    return _threads_from_environment(
        NOISE_THREADS_ENV, min(DEFAULT_NOISE_THREADS, available_cores())
    )


def _threads_from_environment(variable: str, default: int) -> int:
    """The whole number >= 1 in ``$variable``, or ``default`` when it is unset or blank."""
    text = os.environ.get(variable, "").strip()
    if not text:
        return default
    try:
        threads = int(text)
    except ValueError:
        threads = 0
    if threads < 1:
        raise UsageError(f"{variable} = {text!r}: must be a whole number >= 1 (threads)")
    return threads
