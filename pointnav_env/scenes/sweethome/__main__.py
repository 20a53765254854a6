"""``python -m pointnav_env.scenes.sweethome``: runs :func:`.cli.main`."""

import sys

from pointnav_env.scenes.sweethome.cli import main

if __name__ == "__main__":
    sys.exit(main())
