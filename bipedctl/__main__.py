"""``python -m bipedctl``: the ``bipedctl`` command."""

import sys

from bipedctl.cli import main

sys.exit(main())
