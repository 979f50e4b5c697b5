"""How the `uavbench` command prints: tables (rich where installed) and intervals as text."""

from __future__ import annotations

import shutil
from typing import Any, Sequence

__all__ = ["print_table", "ci_text", "num_text"]


def print_table(title: str, header: Sequence[str], rows: list[list[str]], sections: list[int]) -> None:
    """A table with rich when it is installed, plain aligned text otherwise."""
    try:
        from rich.console import Console
        from rich.table import Table
    except ImportError:  # pragma: no cover - rich is optional
        widths = [max(len(str(x)) for x in col) for col in zip(header, *rows)]
        print(title)
        for i, row in enumerate([list(header), *rows]):
            if i - 1 in sections or i == 1:
                print("  ".join("-" * w for w in widths))
            print("  ".join(str(x).ljust(w) for x, w in zip(row, widths)).rstrip())
        return
    table = Table(title=title, title_justify="left", header_style="bold")
    for name in header:
        table.add_column(name, justify="right" if name in ("N", "K", "L (m)") else "left", no_wrap=name != "params")
    for i, row in enumerate(rows):
        table.add_row(*row, end_section=(i + 1) in sections)
    Console(width=max(shutil.get_terminal_size((132, 24)).columns, 132)).print(table)


def ci_text(iv: Any, digits: int = 0) -> str:
    """An `Interval` as "value [low, high]" (the value alone when the interval is a point; "-" for None)."""
    if iv is None:
        return "-"
    if iv.high - iv.low <= 1e-12 * max(1.0, abs(iv.value)):
        return f"{iv.value:.{digits}f}"
    return f"{iv.value:.{digits}f} [{iv.low:.{digits}f}, {iv.high:.{digits}f}]"


def num_text(value: Any, digits: int = 0) -> str:
    """A number with `digits` decimals, "-" for None."""
    return "-" if value is None else f"{value:.{digits}f}"
