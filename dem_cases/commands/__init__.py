"""One module per `dcw` subcommand.

Each module defines ``NAME`` (the subcommand), ``HELP`` (one line), ``add_arguments(parser)`` and
``run(args) -> int``. `dem_cases.cli` discovers the modules here, so adding a subcommand touches no
other file.
"""
