"""Sweep progress on stderr: a tqdm bar on a terminal, plain log lines otherwise.

A whole reproduction (many studies) adds a :class:`Reproduction` to each
study's :class:`Progress`: the label says which study of how many is running,
and every line ends with the rows done over all studies and an ETA for the
rest.
"""
from __future__ import annotations

import sys
import time


class Reproduction:
    """Rows over all the studies of one ``sensorplan reproduce``.

    Parameters
    ----------
    rows : mapping of str to int
        Rows to compute per study, in run order.

    The overall ETA assumes the remaining rows cost the mean of the rows done
    so far; rows differ in cost between studies by orders of magnitude, so it
    says so (``at the mean row time so far``) and is an estimate only.
    """

    def __init__(self, rows):
        self.rows = dict(rows)
        self.total = sum(self.rows.values())
        self.done = 0
        self.current = None
        self.start = time.perf_counter()

    def begin(self, name: str) -> None:
        self.current = name

    def row_done(self) -> None:
        self.done += 1

    @property
    def label(self) -> str:
        names = list(self.rows)
        index = names.index(self.current) + 1 if self.current in names else 0
        return f"{index}/{len(names)} {self.current}"

    def describe(self) -> str:
        elapsed = time.perf_counter() - self.start
        text = f"all studies {self.done}/{self.total} rows, {elapsed:.0f} s"
        if self.done:
            eta = elapsed / self.done * (self.total - self.done)
            text += f", eta {eta:.0f} s at the mean row time so far"
        return text


class Progress:
    """Counts finished and failed rows and shows them with an ETA.

    Parameters
    ----------
    name : str
        Study name (the bar's label).
    total : int
        Rows to compute in this run.
    skipped : int
        Rows already stored (resumed), shown once at the start.
    quiet : bool
        Print nothing.
    overall : Reproduction, optional
        The reproduction this study is part of (label and all-studies counts).
    """

    LOG_EVERY_S = 10.0

    def __init__(self, name: str, total: int, skipped: int = 0, quiet: bool = False, stream=None,
                 overall: Reproduction | None = None):
        self.overall = overall
        if overall is not None:
            overall.begin(name)
            name = overall.label
        self.name, self.total, self.quiet = name, total, quiet
        self.stream = stream or sys.stderr
        self.done = self.failed = 0
        self.start = self._last_log = time.perf_counter()
        self._bar = None
        if quiet:
            return
        if skipped:
            self._log(f"{skipped} rows already stored, {total} to compute")
        if _is_tty(self.stream):
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=name, unit="row", file=self.stream, dynamic_ncols=True)
        else:
            self._log(f"{total} rows to compute")

    def update(self, ok: bool) -> None:
        self.done += 1
        self.failed += 0 if ok else 1
        if self.overall is not None:
            self.overall.row_done()
        if self.quiet:
            return
        if self._bar is not None:
            self._bar.update(1)
            postfix = {"failed": self.failed}
            if self.overall is not None:
                postfix["all"] = self.overall.describe()
            self._bar.set_postfix(postfix, refresh=False)
            return
        now = time.perf_counter()
        step = max(1, self.total // 10)
        if self.done == self.total or self.done % step == 0 or now - self._last_log >= self.LOG_EVERY_S:
            elapsed = now - self.start
            eta = elapsed / self.done * (self.total - self.done)
            overall = f"; {self.overall.describe()}" if self.overall is not None else ""
            self._log(f"{self.done}/{self.total} rows, {self.failed} failed, "
                      f"{elapsed:.1f} s elapsed, eta {eta:.1f} s{overall}")
            self._last_log = now

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()

    def _log(self, text: str) -> None:
        print(f"[{self.name}] {text}", file=self.stream, flush=True)


def _is_tty(stream) -> bool:
    try:
        return stream.isatty()
    except (AttributeError, ValueError):
        return False
