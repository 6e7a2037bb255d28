import sys

from vddo.cli.main import main

sys.exit(main())
