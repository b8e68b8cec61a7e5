"""``python -m dqaf_tui.simulate OUT ...``: the simulate command on its own."""

import sys

from dqaf_tui.simulate.command import main

sys.exit(main())
