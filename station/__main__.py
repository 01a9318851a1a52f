"""python -m station: the same as scamp-station."""

import sys

from .cli import main

sys.exit(main())
