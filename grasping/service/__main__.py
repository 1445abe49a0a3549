"""``python -m grasping.service``: see :mod:`grasping.service.cli`."""

from grasping.service.cli import main

raise SystemExit(main())
