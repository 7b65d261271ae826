"""The benchmark suite: the project measured against real alternatives, side by side.

Run ``python -m benchmarks`` (``make bench``); ``--quick`` for a smoke run,
``--only build,search`` for some sections. It prints a table and writes
``docs/benchmarks.md``. Each section judges the targets
:data:`benchmarks.targets.TARGETS` gives it, by id. Sections:

====================  ==========================================================
``build``             CPGM build vs the scipy EDT construction and the write floor
``search``            admissible A* vs pyastar2d, pure-Python heapq A*, networkx
``speed``             round 3: today's kernel vs round 1's, pyastar2d in its own
                      process, short plans on 1 and 2 threads, goal fields
``repeated``          repeated weighted plans on one cached map, one workspace
``threads``           plans/s on 1 and 2 threads next to a CPU calibration
``service``           in-process vs HTTP vs zenoh latency; wrk throughput
``wire``              a 1000x1000 layer as base64 and as lists
``memory``            peak RSS on 4000x4000; start-up to /readyz, cache warm/cold
====================  ==========================================================
"""
