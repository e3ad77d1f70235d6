"""``python -m qtrhlog`` runs the command-line interface."""

from qtrhlog.cli.app import main

raise SystemExit(main())
