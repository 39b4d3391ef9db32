"""What can be said about a case without running it, and what its runs mean: describing
functions (:mod:`.describing`, :mod:`.observerdf`), harmonic balance (:mod:`.harmonic`), limit
cycles (:mod:`.limitcycle`), absolute stability (:mod:`.absolute`) and proved regions
(:mod:`.regions`), convergence outcomes (:mod:`.convergence`), python-control interop
(:mod:`.interop`) and the scope each analysis covers (:mod:`.scope`)."""
