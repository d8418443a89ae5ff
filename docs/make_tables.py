"""Regenerate the generated tables of the docs from their one definition in the code.

`docs/simulate.md`, "Domains of the arguments": the table of every argument's domain, default and
why, from `vmjax._domains.DOMAINS` (between the `<!-- generated: domains -->` markers). Run
`python docs/make_tables.py` after changing an argument; the tests check the docs are current.
"""

import pathlib
import re

from vmjax._domains import markdown_table

DOC = pathlib.Path(__file__).with_name("simulate.md")
START, END = "<!-- generated: domains (python docs/make_tables.py) -->", "<!-- end generated -->"


def render(text: str) -> str:
    """`text` with its generated block replaced by the current table."""
    block = f"{START}\n{markdown_table()}{END}"
    new, n = re.subn(re.escape(START) + r".*?" + re.escape(END), lambda m: block, text, flags=re.S)
    if n != 1:
        raise SystemExit(f"{DOC}: expected one generated block between {START!r} and {END!r}")
    return new


if __name__ == "__main__":
    DOC.write_text(render(DOC.read_text()))
    print(f"wrote {DOC}")
