"""`python -m app.bench ...`: the same as `formation-designer bench ...`."""
import sys

from . import main

sys.exit(main())
