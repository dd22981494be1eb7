"""Wear kernels: usage remap, 3D noise, image ops and the imperfection masks (pure arrays)."""
