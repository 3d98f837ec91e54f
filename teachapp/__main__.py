"""``python -m teachapp`` is the ``teachapp`` command."""

from teachapp.cli.main import main

raise SystemExit(main())
