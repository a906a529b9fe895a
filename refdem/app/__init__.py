"""Applications built on the refdem library: the ``refdem`` command line
(:mod:`refdem.app.cli`), the demonstration (:mod:`refdem.app.demo`), the throughput bench
scene (:mod:`refdem.app.bench`) and the studies against the paper's tables
(:mod:`refdem.app.studies`).  Library code does not import this package."""
