"""``python -m sna`` runs the command line."""

import sys

from sna.cli import main

sys.exit(main())
