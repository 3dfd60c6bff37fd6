"""``python -m ntheo_pin.cli``: the ``ntheo`` command."""

from .main import console_main

console_main()
