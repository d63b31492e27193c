"""``python -m scara_mj.apps.cli``: the ``scara-mj`` command."""

import sys

from . import main

if __name__ == "__main__":  # not on import (the package's import test imports every module)
    sys.exit(main())
