"""Write ``docs/cli.md``, the command-line reference, from ``sensorplan``'s own parser.

Run ``python docs/make_cli_reference.py`` after changing any option;
``tests/guide/test_guide.py`` fails while ``docs/cli.md`` is out of date.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

WIDTH = "100"  # fixed help width: the file must not depend on the terminal
OUTPUT = Path(__file__).with_name("cli.md")


def _subcommands(parser: argparse.ArgumentParser):
    """``(parser, ...)`` depth first: the parser, then each of its sub-commands."""
    yield parser
    for action in parser._actions:  # argparse has no public accessor for sub-parsers
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                yield from _subcommands(child)


def render() -> str:
    os.environ["COLUMNS"] = WIDTH
    from sensorplan.studies.cli import build_parser

    parts = ["# Command-line reference", "",
             "Generated from the parser by `python docs/make_cli_reference.py`; do not edit by hand.",
             "Exit codes: 0 success; 1 a check failed (or a claim, with `--strict`); 2 bad input or usage",
             "(one line on stderr naming the field), or an output that cannot be written (read-only folder,",
             "full disk; the stored rows are kept); 3 a solver failed or returned a non-finite cost (its status",
             "in the message or JSON); 4 a sweep finished with failed rows (each named on stderr and in",
             "`summary.json`); 130 interrupted (Ctrl-C: the rows stored are kept, rerun to resume).",
             "No traceback is printed unless `--debug` is given (anywhere on the line).", ""]
    for parser in _subcommands(build_parser(lazy=False)):
        parts += [f"## `{parser.prog}`", "", "```text", parser.format_help().rstrip(), "```", ""]
    return "\n".join(parts)


if __name__ == "__main__":
    OUTPUT.write_text(render())
    print(f"wrote {OUTPUT}")
