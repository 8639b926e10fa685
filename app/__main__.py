"""`python -m app` runs the `virtual-surfaces` command line."""

import sys

from app.cli import main

sys.exit(main())
