import sys

from rocketjax.cli import main

sys.exit(main())
