"""The package version: floor 0, so any module may import it (docs/architecture.md)."""
__version__ = "0.1.0"
