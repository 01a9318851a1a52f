"""python -m station: the same as scamp-station."""

import sys

from .commands.main import main

sys.exit(main())
