"""What :func:`usdwear.pipeline.run.process` returns: one :class:`StoryResult` per (mesh,
story) and a :class:`ProcessResult` summary (what ``process --json`` prints)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field

from usdwear.output import contract
from usdwear.schema.targets import SKIPPED_CODE

#: the warning of a mesh with automatic UVs (usdwear.pipeline.auto_uv)
AUTO_UV_CODE = "WearAutoUV"


@dataclass
class StorySample:
    """One time sample of an aging story (its ``usageScale`` is time-sampled): the textures
    made with the usage scale of that time code, content-addressed by its own inputs hash."""

    inputs_hash: str
    textures: dict[str, str]  # channel -> path relative to the overlay's folder
    record: str = ""
    written: bool = False


@dataclass
class StoryResult:
    """What was produced for one (mesh, story)."""

    mesh_path: str
    story: str
    inputs_hash: str
    textures: dict[str, str]  # channel -> path relative to the overlay's folder
    written: bool
    #: UV primvar the material reads and the process options it was made with
    uv_set: str = ""
    options: dict | None = None
    #: the inputs record hashed into inputs_hash, plus ``mesh_bake`` (the bake key of the
    #: mesh alone, to tell its own geometry from its neighbours'), JSON; "" if unknown
    record: str = ""
    #: the UDIM tiles of a mesh laid out in tiles (its ``textures`` hold ``<UDIM>``, as do
    #: every time sample's); ()
    tiles: tuple = ()
    #: time code -> StorySample where the story ages (empty: not time-sampled); the fields
    #: above are then the last sample's, what a reader of the default time gets
    samples: dict[float, StorySample] = field(default_factory=dict)

    def _files(self, textures: dict[str, str]) -> set[str]:
        return set(contract.texture_files(textures, self.tiles))

    def texture_files(self) -> set[str]:
        """Every texture file the material references, each time sample's included, one per
        tile for a tiled layout."""
        files = self._files(self.textures)
        for sample in self.samples.values():
            files |= self._files(sample.textures)
        return files

    def texture_counts(self) -> tuple[int, int]:
        """(textures written, textures skipped) by this run, each file (tile) counted once."""
        if not self.samples:
            count = len(self.texture_files())
            return (count, 0) if self.written else (0, count)
        written = {p for s in self.samples.values() if s.written for p in self._files(s.textures)}
        return len(written), len(self.texture_files() - written)


def _material(result: StoryResult) -> dict:
    """A material as plain nested data: its inputs record and a recorded run look (both kept
    as JSON text in the overlay) as objects; the record's ``look`` is a digest, a string."""
    data = dataclasses.asdict(result)
    data["record"] = json.loads(result.record) if result.record else None
    if data["options"] and isinstance(data["options"].get("look"), str):
        data["options"]["look"] = json.loads(data["options"]["look"])
    for sample in data["samples"].values():
        sample["record"] = json.loads(sample["record"]) if sample.get("record") else None
    data["samples"] = {repr(float(time)): sample for time, sample in data["samples"].items()}
    return data


def _count(n: int, one: str, many: str | None = None) -> str:
    return f"{n} {one if n == 1 else (many or one + 's')}"


@dataclass
class ProcessResult:
    """Summary of one :func:`process` run (``--json`` prints :meth:`as_dict`)."""

    source: str
    overlay: str
    roots: int = 0
    meshes: int = 0
    stories: int = 0
    textures_written: int = 0
    textures_skipped: int = 0
    bakes_cached: int = 0
    bakes_computed: int = 0
    seconds: float = 0.0
    overlay_written: bool = False
    #: texture / temp files no overlay referenced (left by killed or superseded runs), removed
    files_removed: int = 0
    errors: list[str] = field(default_factory=list)
    #: "<mesh> WearMeshSkipped: why" of every helper mesh left out, "<mesh> WearAutoUV: why"
    #: of every mesh given automatic UVs (not errors)
    warnings: list[str] = field(default_factory=list)
    results: list[StoryResult] = field(default_factory=list)

    def as_dict(self) -> dict:
        """Plain data for ``--json``: each material's inputs ``record`` as the object it is
        (``None`` when unknown), not the JSON text the overlay stores."""
        data = {k: v for k, v in self.__dict__.items() if k != "results"}
        data["materials"] = [_material(r) for r in self.results]
        return data

    def _warned(self, code: str) -> int:
        return sum(f"> {code}: " in warning for warning in self.warnings)

    def summary(self) -> str:
        return (
            f"{_count(self.meshes, 'mesh', 'meshes')} x {_count(self.stories, 'story', 'stories')}"
            f" in {_count(self.roots, 'wear root')}: "
            f"{_count(self.textures_written, 'texture')} written, {self.textures_skipped} skipped, "
            f"bakes {self.bakes_computed} computed / {self.bakes_cached} cached, "
            f"{_count(len(self.errors), 'error')}, {self.seconds:.1f} s -> "
            + (self.overlay if self.overlay_written else f"{self.overlay} NOT updated")
            + (
                " (--keep-going: failed meshes keep their previous material)"
                if self.errors and self.overlay_written
                else ""
            )  # fmt: skip
            + (
                f", {_count(self._warned(SKIPPED_CODE), 'helper mesh', 'helper meshes')} skipped"
                if self._warned(SKIPPED_CODE)
                else ""
            )  # fmt: skip
            + (
                f", {_count(self._warned(AUTO_UV_CODE), 'mesh', 'meshes')} with automatic UVs"
                if self._warned(AUTO_UV_CODE)
                else ""
            )  # fmt: skip
            + (f" ({self.files_removed} stale files removed)" if self.files_removed else "")
        )
