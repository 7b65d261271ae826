"""The ``cpgm`` command: ``plan`` and ``render`` on map files, ``maps`` of a running service,
``serve`` the service, ``warmup``.

``plan`` and ``render`` build the request body that ``POST /plan`` and ``POST /maps``
take and have the service's own handler answer it, in this process and with no
limits (:mod:`service.cli.local`), so that the command line and the API cannot
disagree on a default, a check or an answer. The modules:

- :mod:`service.cli.arguments`: the parser, and which option sets which field;
- :mod:`service.cli.mapfiles`: the map file, read and decoded;
- :mod:`service.cli.requests`: the request bodies built from the arguments;
- :mod:`service.cli.local`: the handler in this process;
- :mod:`service.cli.output`: the output formats;
- :mod:`service.cli.failures`: the exit statuses (a failure's is its error code's);
- :mod:`service.cli.commands`: the commands and :func:`main`.
"""

from service.cli.commands import main
from service.cli.failures import EXIT_CODES, Exit

__all__ = ["EXIT_CODES", "Exit", "main"]
