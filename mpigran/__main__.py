"""`python -m mpigran ...` is the `mpigran` command."""
import sys

from .cli import main

sys.exit(main())
