"""The decoded pixels of every sample stage's textures at 256² match the recorded table
(``tests/golden/pixels_256.json``). Recorded before the architecture move, which kept every
pixel; re-recorded since, on purpose, for per-mesh pattern seeds (122 of 160 textures changed;
AO-only channels did not), for dust that gathers in sheltered places, and for the same
bytes on every CPU (issue 21: texel lookup and transcendentals CPU-independent; 93 changed),
and for the AO and curvature grid (issue 22: only the four kitchen handles' texels are fine
enough; 48 changed), and for the FFT blur's unfused complex product (1 changed: a kitchen
handle's normal map, 2 texels by one 16-bit code, now the same at every numpy CPU level).
``python tests/golden/record_pixels.py`` rewrites it: only when a look change is meant to change
pixels, and say so in the commit."""

from __future__ import annotations

import json

from golden.record_pixels import TABLE, current_table


def test_every_texture_of_every_sample_decodes_to_the_recorded_pixels():
    recorded = json.loads(TABLE.read_text())
    now = current_table()
    assert now.keys() == recorded.keys()
    changed = sorted(key for key in recorded if recorded[key] != now[key])
    assert not changed, f"{len(changed)} of {len(recorded)} textures changed: {changed[:8]}"
