import sys

from cpsnav.cli import main

sys.exit(main())
