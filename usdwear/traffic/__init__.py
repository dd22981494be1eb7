"""Usage maps from simulated foot traffic (thesis chapter 5: "a foot traffic simulation could
be used to describe a more exact usage map").

``usdwear traffic`` walks simulated people along walking routes (BasisCurves), casts their
footsteps onto the wear meshes, splats shoe-sized footprints in world units and writes one
usage map per touched mesh, authored as a story's usage maps:

- :mod:`~usdwear.traffic.routes`: routes and handrails read from the stage (metres, world);
- :mod:`~usdwear.traffic.walkers`: lateral places, strides, feet on treads, hand grips;
- :mod:`~usdwear.traffic.surfaces`: rays down onto the wear meshes, texels in the world;
- :mod:`~usdwear.traffic.splat`: contacts per square metre, usage from contacts;
- :mod:`~usdwear.traffic.simulate`: the run, :func:`simulate_traffic` (writes nothing);
- :mod:`~usdwear.traffic.author`: the maps written and authored;
- :mod:`~usdwear.traffic.command`: the command line.
"""
