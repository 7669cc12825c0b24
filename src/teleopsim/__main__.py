"""``python -m teleopsim`` runs the command-line interface."""

from teleopsim.cli import console_main

raise SystemExit(console_main())
