"""Does a calm story keep the artist's detail? (issue 24, part 2)

    python benchmarks/bench_artist_detail.py ASSET.usd --prim /Bishop [--mesh PATH]
        [--resolution N]

Copies the asset's folder to a temp folder, applies WearAPI with ``--finish bound`` and two
stories (``calm``: usage 0; ``busy``: a usage map worn on its right half), processes it at
default settings (or ``--resolution N``, e.g. what ``wear:texelDensity`` alone gave before the
artist's density counted) and measures, on the calm story's base colour: the share of the
artist's high-frequency energy it keeps. The artist's base colour is read into the wear UVs
(usdwear's own source read) at the resolution its textures carry (the one ``info`` reports,
at least the wear map's); the wear texture is brought up to it (bilinear) if smaller. The band
is above a quarter of the artist texture's Nyquist frequency (0.125 cycles per artist texel),
isolated by subtracting a Gaussian of sigma 1 / (2 pi f); energy is the mean square of the band
over calm texels (not up-facing, two texels inside the islands). Goal: >= 90 %.
Prints the resolution and where it came from, the seconds of the run and the ratio.
"""

from __future__ import annotations

import argparse
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from machine import describe
from scipy import ndimage

REPO = Path(__file__).resolve().parents[1]


def usdwear(*args, cwd: Path) -> str:
    command = [sys.executable, "-m", "usdwear", *map(str, args)]
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stdout}\n{done.stderr}")
    return done.stdout


def band_energy(image: np.ndarray, mask: np.ndarray, sigma: float) -> float:
    """Mean square over ``mask`` of ``image`` (H, W, 3) minus its Gaussian blur."""
    low = np.stack([ndimage.gaussian_filter(image[..., c], sigma) for c in range(3)], -1)
    band = image - low
    return float(np.mean(band[mask] ** 2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("asset", type=Path)
    parser.add_argument("--prim", required=True, help="the prim to apply WearAPI to")
    parser.add_argument("--mesh", help="the mesh to measure (default: the first wear mesh)")
    parser.add_argument("--resolution", type=int)
    args = parser.parse_args()
    sys.path.insert(0, str(REPO))
    from pxr import Usd

    from usdwear.bake import BakeSettings, bake_mesh
    from usdwear.bake.lookup import lookup_only_maps
    from usdwear.files.textures import encode_srgb, read_image, write_texture
    from usdwear.output import contract
    from usdwear.pipeline.tasks import effective_summary
    from usdwear.source import read_source_look
    from usdwear.usd.geometry import extract_mesh

    print(describe())
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "asset"
        shutil.copytree(args.asset.parent, folder)
        asset = folder / args.asset.name
        usage = np.zeros((256, 256), np.float32)
        usage[:, 128:] = 1.0
        write_texture(folder / "busy_usage.png", usage, kind="data")
        usdwear("apply", args.prim, asset, "--finish", "bound", "--story", "calm",
                "--usage-scale", "0", cwd=folder)  # fmt: skip
        usdwear("apply", args.prim, asset, "--story", "busy", "--usage-map",
                "./busy_usage.png", cwd=folder)  # fmt: skip
        stage = Usd.Stage.Open(str(asset))
        meshes = [p for p in Usd.PrimRange(stage.GetPrimAtPath(args.prim)) if p.IsA("Mesh")]
        mesh = stage.GetPrimAtPath(args.mesh) if args.mesh else meshes[0]
        summary = effective_summary(mesh)
        print(f"{mesh.GetPath()}: resolution {summary['resolution']} "
              f"({summary['resolution_from']})")  # fmt: skip
        env_args = ["--resolution", args.resolution] if args.resolution else []
        os.environ.setdefault("USDWEAR_CACHE", str(Path(tmp) / "cache"))
        started = time.perf_counter()
        usdwear("process", asset, *env_args, cwd=folder)
        print(f"process: {time.perf_counter() - started:.1f} s")
        overlay_path = asset.with_name(asset.stem + ".wear" + asset.suffix)
        overlay = Usd.Stage.Open(str(overlay_path))
        overlay.GetPrimAtPath(args.prim).GetVariantSet("wearStory").SetVariantSelection("calm")
        texture = None
        for prim in overlay.Traverse():
            data = (
                prim.GetCustomDataByKey(contract.PROVENANCE_KEY) if prim.IsA("Material") else None
            )
            if data and data.get("story") == "calm" and data.get("mesh") == str(mesh.GetPath()):
                texture = overlay_path.parent / data["textures"]["baseColor"]
        if texture is None:
            raise SystemExit("no calm material in the overlay")
        wear = read_image(texture)[..., :3]
        n = wear.shape[0]
        reference_n = max(n, summary["resolution"])
        geometry = extract_mesh(mesh)
        look = read_source_look(mesh, geometry, lookup_only_maps(geometry, reference_n))
        artist = encode_srgb(np.clip(look.base_color, 0.0, 1.0))
        if reference_n != n:
            wear = ndimage.zoom(wear, (reference_n / n, reference_n / n, 1), order=1)
        maps = bake_mesh(geometry, settings=BakeSettings(resolution=reference_n, ao_rays=1))
        inside = ndimage.binary_erosion(maps.coverage, iterations=2)
        calm = inside & (np.asarray(maps.up_facing) < 0.5)
        artist_density = float(summary["resolution_from"].split(": ")[1].split()[0]) if (
            "bound textures" in summary["resolution_from"]) else None  # fmt: skip
        # a quarter of the artist's Nyquist (0.125 cycles per artist texel), in cycles per
        # reference texel: times the artist texels one reference texel spans
        per_texel = 1.0
        if artist_density:
            from usdwear.wear.mesh_measures import density_texels

            per_texel = density_texels(geometry, artist_density) / reference_n
        cutoff = 0.125 * per_texel
        sigma = 1.0 / (2.0 * math.pi * cutoff)
        wear_energy, artist_energy = (
            band_energy(wear, calm, sigma),
            band_energy(artist, calm, sigma),
        )
        kept = wear_energy / max(artist_energy, 1e-12)
        r = np.corrcoef(wear[calm][:, 1], artist[calm][:, 1])[0, 1]
        print(f"band energy: wear {wear_energy:.3g}, artist {artist_energy:.3g}; "
              f"calm green channel r = {r:.3f}")  # fmt: skip
        print(f"calm base colour at {n}^2 (reference {reference_n}^2, {int(calm.sum())} calm "
              f"texels, band sigma {sigma:.2f} texels): keeps {100 * kept:.1f} % of the "
              "artist's high-frequency energy (goal >= 90 %)")  # fmt: skip


if __name__ == "__main__":
    main()
