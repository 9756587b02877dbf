"""The subcommands of ``crashrecon``, one module each: its parser (``add_parser``) beside its
handler (``run``). What they share lives in ``common`` (checks and errors) and ``media``
(pictures and the hand-over page)."""

from . import reconstruct, render, simulate, uncertainty, validate

COMMANDS = (simulate, reconstruct, uncertainty, validate, render)
"""The command modules in the order ``--help`` lists them."""
