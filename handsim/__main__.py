"""``python -m handsim`` runs the command line."""

import sys

from handsim.cli import main

sys.exit(main())
