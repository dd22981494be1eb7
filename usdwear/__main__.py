"""``python -m usdwear`` runs the command line."""

from usdwear.cli import main

raise SystemExit(main())
