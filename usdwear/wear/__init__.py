"""Wear kernels on arrays: usage remap (:mod:`.usage`), the artist's parameters
(:mod:`.parameters`), where the noise runs (:mod:`.texels`), the story-independent patterns
(:mod:`.patterns`, phase 1) and the imperfection masks of a story (:mod:`.masks`, phase 2)."""
