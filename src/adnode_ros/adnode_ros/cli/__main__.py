"""``python -m adnode_ros.cli``: the ``adnode`` command."""

import sys

from adnode_ros.cli import main

if __name__ == "__main__":
    sys.exit(main())
