"""``python -m ntheo_pin.cli``: the ``ntheo`` command."""

import sys

from .main import main

sys.exit(main())
