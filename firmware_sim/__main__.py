"""python -m firmware_sim: the same as scamp-sim."""

import sys

from .cli import main

sys.exit(main())
