"""Progress on long work, on stderr, only where a person is watching."""

from __future__ import annotations

import sys
from contextlib import contextmanager


@contextmanager
def tick_progress(enabled: bool, total: int, label: str):
    if not enabled or not sys.stderr.isatty():
        yield None
        return
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        TextColumn("tick {task.completed}/{task.total}"),
        TimeElapsedColumn(),
        transient=True,
    ) as bar:
        task = bar.add_task(label, total=total)
        yield lambda k, _total: bar.update(task, completed=k)
