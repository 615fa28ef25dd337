"""`python -m twowheel`: the `twowheel` command."""

import sys

from twowheel.train.cli import main

sys.exit(main())
