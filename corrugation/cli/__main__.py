"""``python -m corrugation.cli``: the console script."""

import sys

from corrugation.cli.main import main

sys.exit(main())
