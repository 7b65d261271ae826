"""The paper's experiments (section 4.2.3) re-run on this project's core.

``python -m paper`` (``make paper``) runs the protocol on seeded random maps and
writes ``docs/paper.md``, its figures under ``docs/paper/`` and the tables as
``docs/paper/tables.json``. Modules:

======================  ========================================================
``paper.protocol``      the protocol as data, and its seeded 20 x 20 maps
``paper.published``     the paper's own numbers (Tables 1-3, abstract, 4.1, 5)
``paper.experiments``   the planners compared, and the tables as plain data
``paper.analysis``      measures apart from the core's search (fewest danger
                        cells, cells any A* must expand, cells beside obstacles)
``paper.report``        the markdown, rendered from those tables alone
``paper.figures``       the map and path pictures, drawn with Pillow
``paper.charts``        Figure 10's charts; the only module that needs matplotlib
======================  ========================================================

Everything but ``paper.charts`` runs with the core's dependencies, so the test
that the committed tables match a recomputation runs in ``make test``.
"""
