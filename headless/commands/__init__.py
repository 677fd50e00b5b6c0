"""One module per harness command: ``add_parser(subparsers)`` and ``run(args) -> report``."""
