"""Procedural builders for the bundled sample stages (thesis 3.1.1, figures 3.1-3.5).

Not part of the ``usdwear`` package: only ``sample_stages/generate.py`` uses it. The modules
build meshes with non-overlapping UV charts (:mod:`.meshbuild`), pack the charts into the unit
square (:mod:`.uvpack`), paint usage maps in each mesh's UV space (:mod:`.paint`) and author
the stages (:mod:`.authoring`).
"""
