"""``python -m teleopsim`` runs the command-line interface."""

from teleopsim.cli import main

raise SystemExit(main())
