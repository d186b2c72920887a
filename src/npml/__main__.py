"""``python -m npml``: the ``npml`` command line (see :mod:`npml.cli`)."""

from .cli import main

raise SystemExit(main())
