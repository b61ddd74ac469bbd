import sys

from lbmsk.cli.main import main

sys.exit(main())
