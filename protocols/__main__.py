"""``python -m protocols`` is the ``rheo`` command (handy without an installed entry point)."""

from protocols.cli import main

main(prog_name="rheo")
