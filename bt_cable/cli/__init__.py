"""Command-line entry points (`bt-run`)."""
