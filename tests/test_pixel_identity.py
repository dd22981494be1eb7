"""The decoded pixels of every sample stage's textures at 256² match the table recorded before
the architecture move (``tests/golden/pixels_256.json``; ``python tests/golden/record_pixels.py``
rewrites it, on purpose only, when a look change is meant to change pixels)."""

from __future__ import annotations

import json

from golden.record_pixels import TABLE, current_table


def test_every_texture_of_every_sample_decodes_to_the_recorded_pixels():
    recorded = json.loads(TABLE.read_text())
    now = current_table()
    assert now.keys() == recorded.keys()
    changed = sorted(key for key in recorded if recorded[key] != now[key])
    assert not changed, f"{len(changed)} of {len(recorded)} textures changed: {changed[:8]}"
