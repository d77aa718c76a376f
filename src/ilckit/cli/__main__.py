"""``python -m ilckit.cli``."""

import sys

from ilckit.cli import main

sys.exit(main())
