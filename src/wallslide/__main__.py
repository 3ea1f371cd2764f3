"""``python -m wallslide`` is the ``wallslide`` command."""

from .cli import main

raise SystemExit(main())
