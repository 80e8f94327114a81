"""`python -m app.cli ...`: the formation-designer command."""
import sys

from . import main

sys.exit(main())
