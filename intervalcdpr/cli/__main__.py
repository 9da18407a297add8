import sys

from intervalcdpr.cli import main

sys.exit(main())
