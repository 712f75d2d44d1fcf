import sys

from cmms_drake.cli import main

sys.exit(main())
