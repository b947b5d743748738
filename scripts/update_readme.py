"""Regenerate the README's parameter table from the one parameter table in the code.

Run ``python scripts/update_readme.py``; test_parameters.py checks it is up to date.
"""

from __future__ import annotations

from pathlib import Path

from vehicle_state_estimator.parameters import markdown_table

README = Path(__file__).resolve().parents[1] / "README.md"
BEGIN = "<!-- parameter table: generated, do not edit -->"
END = "<!-- end of parameter table -->"


def main() -> None:
    """Replace the text between the two markers."""
    text = README.read_text()
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    README.write_text(f"{head}{BEGIN}\n{markdown_table()}\n{END}{tail}")


if __name__ == "__main__":
    main()
