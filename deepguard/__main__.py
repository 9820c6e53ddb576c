"""``python -m deepguard`` runs the command line."""

import sys

from deepguard.cli import main

sys.exit(main())
