"""Pure array kernels below every other floor: seam-free 3D noise (:mod:`.noise`) and the
image operations of the thesis's filters (:mod:`.ops`). They read no environment, no files
and no USD: thread counts come in as arguments."""
