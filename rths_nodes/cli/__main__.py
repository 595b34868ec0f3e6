"""`python -m rths_nodes.cli COMMAND …`: the `rths` command."""
import sys

from . import main

sys.exit(main())
