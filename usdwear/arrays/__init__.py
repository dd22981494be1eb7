"""The array contracts between the phases: a mesh's geometry (``mesh.MeshGeometry``), its baked
maps (``baked.BakedMaps``) and the UDIM tile maths of a UV layout (``udim``); numpy only."""
