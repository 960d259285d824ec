"""``python -m apverify``: the ``apverify`` command."""

import sys

from apverify.cli import main

sys.exit(main())
