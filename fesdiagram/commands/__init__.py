"""One module per CLI subcommand; each defines ``register(subparsers)``.

``register`` adds its parser and sets ``func`` (called with the parsed namespace, returns the
exit code). Heavy imports (pydrake, matplotlib) happen inside ``func`` so ``--help`` stays fast.
``hardware_confirm.py`` is not a subcommand: the ``--hardware --port`` confirmation that
``run``, ``session`` and ``identify --hardware`` share.
"""
