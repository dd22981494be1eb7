"""Same bytes on every CPU path (issue 21): a small piece of each thing that once differed
between an AVX-512 and an AVX2-only machine, made in child processes with the CPU path
forced, byte for byte against a child on this machine's own path.

The piece: the UV lookup of a sphere, embree hits of random rays (triangle, barycentrics,
distance), the compiled noise kernels (numba for the forced CPU, ``NUMBA_CPU_NAME``), the test
cube's stage processed at 128² (noise, materials, wear, relief normals,
AO, PNG), a wood sample at fine positions, a traffic contact field and wide and narrow
Gaussian blurs (the wide one runs through FFTs: numpy's complex multiply fuses with FMA3).
Forced (see
``tests/cpu_force/sitecustomize.py`` and ``benchmarks/cpu_paths.py``, which runs everything):

* ``no-avx512``: numpy without its AVX-512 targets, embree at AVX2, OpenBLAS at Haswell (the
  reporter's AVX2 EPYC); skipped where numpy runs no AVX-512 target anyway;
* ``no-avx2``: numpy at its x86-64-v2 baseline (SSE4.2), embree at SSE4.2, OpenBLAS at
  Prescott; skipped where numpy runs no AVX2 target anyway (then it is the native path).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy._core._multiarray_umath import __cpu_features__

REPO = Path(__file__).resolve().parents[1]

#: name -> (numpy target that must be present for the path to differ from native, environment)
FORCED = {
    "no-avx512": (
        "X86_V4",
        {
            "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",
            "USDWEAR_FORCE_EMBREE": "isa=avx2",
            "OPENBLAS_CORETYPE": "Haswell",
            # the compiled noise (usdwear.kernels.noise_compiled) for an AVX2 CPU, its own
            # numba cache entry (the cache is keyed by CPU name and features)
            "NUMBA_CPU_NAME": "haswell",
            "NUMBA_CPU_FEATURES": "+avx2,+fma",  # without it numba keeps the host's features
        },
    ),
    "no-avx2": (
        "X86_V3",
        {
            "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR",
            "USDWEAR_FORCE_EMBREE": "isa=sse4.2",
            "OPENBLAS_CORETYPE": "Prescott",
            "NUMBA_CPU_NAME": "x86-64-v2",
            "NUMBA_CPU_FEATURES": "+sse4.2",
        },
    ),
}

CHILD = r"""
import hashlib, json, shutil, sys, tempfile
from pathlib import Path
import numpy as np
repo = Path(sys.argv[1])
sys.path.insert(0, str(repo / "tests"))
import OpenImageIO as oiio
from numpy._core._multiarray_umath import __cpu_features__
import usdwear
from meshes import uv_sphere
from usdwear.bake.lookup import texel_lookup
from usdwear.materials.wood import wood
from usdwear.pipeline import ProcessOptions, process
from usdwear.raytrace import RayScene
from usdwear.traffic.splat import ContactField, footprint_contacts, usage_from_contacts

def md5(*arrays):
    digest = hashlib.md5()
    for a in arrays:
        a = np.ascontiguousarray(a)
        digest.update(a.tobytes() + str((a.dtype, a.shape)).encode())
    return digest.hexdigest()

out = {}
sphere = uv_sphere()
lookup = texel_lookup(sphere, 256)
out["lookup"] = md5(lookup.sample_triangle, lookup.sample_barycentric, lookup.source)
rng = np.random.default_rng(21)
scene = RayScene([(sphere.points, sphere.triangles)], workers=2)
origins = rng.uniform(-2.0, 2.0, (100_000, 3))
hits = scene.intersect(origins, rng.uniform(-1.0, 1.0, (100_000, 3)) - 0.3 * origins)
out["rays"] = md5(hits.triangle, hits.mesh, hits.u, hits.v, hits.distance)
position = rng.uniform(-0.5, 0.5, (64, 64, 3)).astype(np.float32)
sample = wood(position, pattern_scale=0.3, seed=7, texel_size=0.001, workers=1)
out["wood"] = md5(sample.base_color, sample.roughness, sample.height)
steps = rng.uniform(-1.0, 1.0, (2000, 3)) * (1.0, 1.0, 0.3)
angle = rng.uniform(0.0, 2.0 * np.pi, 2000)
forward = np.column_stack([np.cos(angle), np.sin(angle), np.zeros(2000)])
field = ContactField([footprint_contacts(steps, forward, np.ones(2000), (0, 0, 1))], (0, 0, 1))
points = rng.uniform(-1.0, 1.0, (50_000, 3)) * (1.0, 1.0, 0.3)
out["traffic"] = md5(usage_from_contacts(field.density(points), 3.0))
from usdwear.kernels import fixedmath as fm
x = rng.uniform(-40.0, 40.0, 20_000)
out["fixedmath"] = md5(fm.exp(x), fm.expm1(x), fm.log(np.abs(x)), fm.tanh(x),
                       fm.arctan2(x, x[::-1]), fm.power(np.abs(x), 0.45),
                       fm.gaussian_filter(x.reshape(100, 200), 2.5, mode="nearest"))
from usdwear.kernels.ops import gaussian_blur
field = rng.random((300, 200), dtype=np.float32)
out["fft_blur"] = md5(gaussian_blur(field, 9.0), gaussian_blur(field, 2.0))
from usdwear.kernels import noise
cloud = rng.uniform(-3.0, 3.0, (300_000, 3)).astype(np.float32)
out["noise"] = md5(noise.fbm(cloud, scale=0.05, seed=3, octaves=5, stretch=(9.0, 1.0, 1.0)),
                   noise.worley(cloud, scale=0.02, seed=4))
out["noise_compiled"] = noise.USE_COMPILED
with tempfile.TemporaryDirectory() as tmp:
    shutil.copytree(repo / "sample_stages" / "test_cube", Path(tmp) / "test_cube")
    result = process(Path(tmp) / "test_cube" / "test_cube.usda",
                     ProcessOptions(resolution=128, ao_rays=4))
    assert not result.errors, result.errors
    for record in result.results:
        for channel, relative in sorted(record.textures.items()):
            image = oiio.ImageInput.open(str(Path(tmp) / "test_cube" / relative))
            spec = image.spec()
            pixels = image.read_image(0, 0, 0, spec.nchannels, spec.format)
            image.close()
            out[f"{record.mesh_path}:{record.story}:{channel}"] = md5(pixels)
out["cpu"] = {name: bool(on) for name, on in __cpu_features__.items()}
out["usdwear"] = usdwear.__file__
print(json.dumps(out))
"""


def _child(overrides: dict[str, str]) -> dict:
    env = dict(os.environ)
    for name in (
        "NPY_DISABLE_CPU_FEATURES",
        "OPENBLAS_CORETYPE",
        "USDWEAR_FORCE_EMBREE",
        "NUMBA_CPU_NAME",
        "NUMBA_CPU_FEATURES",
    ):
        env.pop(name, None)
    env.update(overrides)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO), str(REPO / "tests" / "cpu_force")])
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(REPO)], env=env, capture_output=True, text=True, cwd=REPO
    )
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def native() -> dict:
    return _child({})


@pytest.mark.parametrize("path", sorted(FORCED))
def test_a_forced_cpu_path_makes_the_same_bytes(path, native):
    target, overrides = FORCED[path]
    if not __cpu_features__.get(target):
        pytest.skip(f"numpy runs no {target} target on this CPU: {path} is the native path")
    forced = _child(overrides)
    assert Path(forced["usdwear"]).resolve().is_relative_to(REPO)
    assert not forced["cpu"][target], f"NPY_DISABLE_CPU_FEATURES did not turn {target} off"
    keys = sorted(k for k in native if k not in ("cpu", "usdwear"))
    assert len(keys) > 5 and sorted(k for k in forced if k not in ("cpu", "usdwear")) == keys
    assert native["noise_compiled"] and forced["noise_compiled"]
    changed = [key for key in keys if forced[key] != native[key]]
    assert not changed, f"{path}: {changed}"


def test_shared_edges_and_overlaps_go_to_one_triangle_whatever_the_order():
    """The UV raster's tie rule: a centre on a shared edge, or under overlapping triangles,
    goes to the triangle it lies deepest in, then the lowest index; never to the input order."""
    from usdwear.bake.uv_raster import covering_triangles

    # a square split along its diagonal (texel centres of an even grid lie on it), plus a
    # copy of the lower triangle shifted a little (overlapping UVs)
    uvs = np.array(
        [
            [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
            [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
            [[0.1, 0.0], [1.0, 0.0], [1.0, 0.9]],
        ]
    )
    triangle, barycentric = covering_triangles(uvs, 8)
    assert (triangle >= 0).all()
    diagonal = np.eye(8, dtype=bool)[::-1]  # row 0 = top: the centres with u == t
    assert (triangle[diagonal] == 0).all()  # a tie between 0 and 1: the lowest index
    for order in ([2, 1, 0], [1, 2, 0], [0, 2, 1]):
        again, bary = covering_triangles(uvs[order], 8)
        mapped = np.where(again >= 0, np.asarray(order)[again], -1)
        agrees = mapped == triangle
        # only exact ties may go elsewhere (to the lowest index of the new order)
        assert agrees[~diagonal].all()
        assert np.array_equal(bary[agrees & ~diagonal], barycentric[agrees & ~diagonal])
    # barycentrics give the centre back
    rows, cols = np.indices((8, 8))
    centre = np.stack([(cols + 0.5) / 8, 1.0 - (rows + 0.5) / 8], axis=-1)
    corners = uvs[triangle]
    b = barycentric.astype(np.float64)
    back = (1 - b[..., :1] - b[..., 1:]) * corners[..., 0, :] + b[..., :1] * corners[..., 1, :]
    back += b[..., 1:] * corners[..., 2, :]
    assert np.abs(back - centre).max() < 1e-6


def _ulps(values: np.ndarray, exact: np.ndarray) -> float:
    return float(np.max(np.abs(values - exact) / np.spacing(np.abs(exact))))


def test_fixed_math_is_within_a_few_ulp_of_the_c_library():
    """The documented accuracy of kernels/fixedmath against Python's math (the C library)."""
    import math

    from usdwear.kernels import fixedmath as fm

    rng = np.random.default_rng(0)
    wide = np.concatenate([rng.uniform(-700.0, 700.0, 5000), rng.uniform(-1.0, 1.0, 5000)])
    near = np.concatenate([rng.uniform(-30.0, 30.0, 5000), rng.uniform(-0.4, 0.4, 5000)])
    positive = np.exp(rng.uniform(-700.0, 700.0, 10_000))
    for fn, reference, xs, bound in (
        (fm.exp, math.exp, wide, 2),
        (fm.expm1, math.expm1, near, 5),
        (fm.log, math.log, positive, 3),
        (fm.tanh, math.tanh, near, 5),
    ):
        exact = np.array([reference(v) for v in xs])
        assert _ulps(fn(xs), exact) <= bound, fn.__name__
    y, x = rng.normal(size=(2, 10_000))
    exact = np.array([math.atan2(a, b) for a, b in zip(y, x, strict=True)])
    assert _ulps(fm.arctan2(y, x), exact) <= 6
    t = rng.uniform(0.0, 1.0, 10_000).astype(np.float32)
    gamma = fm.power(t, 1.0 / 2.2).astype(np.float32)
    exact = np.power(t.astype(np.float64), 1.0 / 2.2)
    assert np.all(np.abs(gamma - exact) <= np.spacing(np.float32(1.0)))  # float32 rounding
    # edges
    assert fm.exp([-np.inf, 0.0, 800.0]).tolist() == [0.0, 1.0, np.inf]
    assert np.isnan(fm.exp([np.nan])).all() and np.isnan(fm.log([-1.0, np.nan])).all()
    assert fm.log([0.0, 1.0, np.inf]).tolist() == [-np.inf, 0.0, np.inf]
    assert fm.tanh([0.0, 40.0, -40.0]).tolist() == [0.0, 1.0, -1.0]
    assert fm.arctan2([0.0, 1.0, 0.0], [0.0, 0.0, -1.0]).tolist() == [0.0, math.pi / 2, math.pi]
    # scipy's Gaussian filter, with these taps
    from scipy import ndimage

    grid = rng.normal(size=(40, 50))
    for mode in ("nearest", "constant", "reflect"):
        ours = fm.gaussian_filter(grid, 1.7, mode=mode, truncate=3.0)
        assert np.allclose(ours, ndimage.gaussian_filter(grid, 1.7, mode=mode, truncate=3.0))
