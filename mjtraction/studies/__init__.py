"""Many runs, one question: parameter sweeps (:mod:`.sweep`), the controller benchmark
(:mod:`.benchmark` on the scenario library :mod:`.scenarios`), the fidelity atlas
(:mod:`.atlas`), proved maps (:mod:`.provedmap`), and the worker processes they run on
(:mod:`.pools`, :mod:`.cluster`)."""
