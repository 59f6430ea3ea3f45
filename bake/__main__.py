import sys

# ``python -m bake`` is ``penumbra``: the one entry point, which adds the runtime's commands.
from penumbra_cli import main

sys.exit(main())
