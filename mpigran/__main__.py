"""`python -m mpigran ...` is the `mpigran` command."""
import sys

if sys.argv[1:2] == ["run"]:       # first, before any import: a signal in start-up is not fatal
    from .stopsignal import install
    install()
from .cli import main   # noqa: E402

sys.exit(main())
