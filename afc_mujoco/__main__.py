"""``python -m afc_mujoco``: the same command line as ``afc-mujoco``."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
