"""``python -m app`` runs the p2v command line."""

import sys

from app.cli import main

sys.exit(main())
