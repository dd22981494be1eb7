"""``usdwear process`` as a package of phases, each a module:

- :mod:`.tasks`: options, root/mesh tasks, collect and geometry extraction;
- :mod:`.provenance`: the inputs record of a (mesh, story) and its hash;
- :mod:`.derive`: usage and PBR channels from arrays (reads nothing from disk);
- :mod:`.write`: texture files;
- :mod:`.run`: ``process`` = collect → bake → derive → write → author → sweep;
- :mod:`.inspect`: bake maps and debug maps for looking at.

What it writes and how it is named is :mod:`usdwear.output`'s. The public names are
re-exported from :mod:`usdwear` itself (``process``, ``ProcessOptions``, ``ProcessResult``).
"""

from usdwear.pipeline.inspect import bake_to_images, debug_maps
from usdwear.pipeline.provenance import (
    CurrentInputs,
    current_inputs,
    expected_inputs_hash,
    inputs_hash,
    inputs_record,
    record_digest,
    recorded_options,
    recorded_options_of,
)
from usdwear.pipeline.run import (
    MeshBake,
    ProcessResult,
    Run,
    StoryPlan,
    StoryResult,
    author_output,
    bake_mesh_maps,
    collect_meshes,
    derive_story,
    mesh_bake_key,
    open_run,
    plan_story,
    process,
    process_mesh,
    sweep_folder,
    write_story,
)
from usdwear.pipeline.tasks import (
    MeshTask,
    ProcessOptions,
    RootTask,
    cache_directory,
    collect,
    extract_geometry,
)

__all__ = [
    "CurrentInputs",
    "MeshBake",
    "MeshTask",
    "ProcessOptions",
    "ProcessResult",
    "RootTask",
    "Run",
    "StoryPlan",
    "StoryResult",
    "author_output",
    "bake_mesh_maps",
    "bake_to_images",
    "cache_directory",
    "collect",
    "collect_meshes",
    "current_inputs",
    "debug_maps",
    "derive_story",
    "expected_inputs_hash",
    "extract_geometry",
    "inputs_hash",
    "inputs_record",
    "mesh_bake_key",
    "open_run",
    "plan_story",
    "process",
    "process_mesh",
    "record_digest",
    "recorded_options",
    "recorded_options_of",
    "sweep_folder",
    "write_story",
]
