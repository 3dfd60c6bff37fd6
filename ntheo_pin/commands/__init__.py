"""Sub-commands of ``ntheo`` beyond the core ones in :mod:`ntheo_pin.cli`.

Each module here defines ``register(subparsers)`` that adds one or more
parsers with ``set_defaults(func=run)``, where ``run(args) -> int`` returns the
exit code.  :func:`ntheo_pin.cli.build_parser` discovers the modules.
"""
