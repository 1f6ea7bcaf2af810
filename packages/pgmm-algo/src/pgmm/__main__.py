"""``python -m pgmm`` runs the ``pgmm`` command line."""

import sys

from pgmm.cli import main

sys.exit(main())
