import sys

from vddo.cli import main

sys.exit(main())
