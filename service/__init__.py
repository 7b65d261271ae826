"""The CPGM planning service: one planning core behind HTTP (FastAPI) and Eclipse Zenoh.

``service`` turns wire formats into calls of the pure ``cpgm`` core and its
results back into wire formats; the state (map cache, worker pool, zenoh
session) lives here, created when the service starts and closed when it stops.
"""
