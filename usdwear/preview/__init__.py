"""``usdwear preview``: headless CPU pictures of every story (embree ray tracing, no Hydra).

- :mod:`usdwear.preview.camera` — cameras (USD Camera prims or automatic framing) and rays
- :mod:`usdwear.preview.shading` — UsdPreviewSurface networks: reading and evaluation
- :mod:`usdwear.preview.render` — the renderer (pure arrays in, linear image out)
- :mod:`usdwear.preview.scene` — stories, session-layer selection, meshes and materials
- :mod:`usdwear.preview.sheet` — contact sheets, bake-map grids, a built-in bitmap font
- :mod:`usdwear.preview.command` — the ``usdwear preview`` command (``add_parser``, ``run``)
"""
