"""The ground floor: what every layer of the toolkit uses and that knows nothing of the others.

Errors and faults (:mod:`groundwork.errors`), typed-config helpers (:mod:`groundwork.configs`),
atomic output files (:mod:`groundwork.files`), one writer per output folder
(:mod:`groundwork.locks`), stopping on a signal at a safe point (:mod:`groundwork.stopping`),
progress bars (:mod:`groundwork.progress`),
user settings from YAML and ``KEY=VALUE`` pairs (:mod:`groundwork.settings`), the
``metrics.csv`` table format (:mod:`groundwork.tables`) and two shape checks
(:mod:`groundwork.cover`, :mod:`groundwork.matrices`).  It imports nothing of the
project, so ``partitioning``, the environments, the learners, discovery, the studies
and the benchmarks may all import it (ARCHITECTURE.md, "Layers").
"""
