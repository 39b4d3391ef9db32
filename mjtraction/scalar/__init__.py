"""One scalar definition per formula, used as floats, over lanes and compiled: numba on
demand (:mod:`.jit`: ``register_jitable``, libm's functions, ``clip``, ``select``, the
capability :class:`~.jit.StepKernel`), a kernel as Python and as a numba ufunc
(:mod:`.kernel`), and lanes: cases of one structure stacked into one model (:mod:`.lanes`).
The bottom layer: the models, the loop and the engines all build on it; it imports none of
them."""
