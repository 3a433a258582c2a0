"""``python -m pdr``: the same as the ``pdr`` command."""

import sys

from pdr.cli import main

sys.exit(main())
