"""``python -m service.cli``: the ``cpgm`` command."""

import sys

from service.cli import main

sys.exit(main())
