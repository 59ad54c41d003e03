"""``python -m ampkit`` (and ``torchrun -m ampkit train ...``): the ``ampkit`` command line."""

from ampkit.cli import main

raise SystemExit(main())
