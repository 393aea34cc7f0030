"""``python -m codescape.cli``."""

import sys

from . import main

sys.exit(main())
