"""``python -m robots.server``: see :mod:`robots.server.cli`."""

from robots.server.cli import main

raise SystemExit(main())
