"""``python -m geotri``: the ``geotri`` command."""
import sys

from geotri.cli import main

sys.exit(main())
