import sys

from garment_ops.cli import main

sys.exit(main())
