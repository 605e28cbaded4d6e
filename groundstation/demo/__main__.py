"""``python -m groundstation.demo``: the demo (same options as ``groundstation demo``)."""

import sys

from groundstation.demo.run import main

sys.exit(main())
