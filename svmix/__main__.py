"""`python -m svmix ...` is the `svmix` command."""

import sys

from .cli import main

sys.exit(main())
