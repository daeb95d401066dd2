"""``python -m freqsep`` is the ``freqsep`` command."""

from .cli import main

raise SystemExit(main())
