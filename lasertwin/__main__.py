"""``python -m lasertwin``: the ``lasertwin`` command."""

from lasertwin.apps.cli import main

raise SystemExit(main())
