"""What a long command says while it works: one line per stage that ends with its time, and
progress bars for the long loops (SAM over the views, the denoising steps, the MuJoCo trials,
datagen, training, a benchmark run).

Bars are drawn only where someone watches them: on stderr when it is a terminal (or in a
Jupyter kernel, where tqdm draws a widget). Anywhere else (a pipe, a log file, ``--json``, the
tests) ``bar`` returns a silent stand-in with the same methods, so a log holds no carriage
returns and no half-drawn bars, and stdout is never touched.

Stage lines (``StageLines``): a stage's line is written when it starts and finished with its
time when it ends, "[<session>] segment ... 3.2 s". On a terminal a bar may take the line
while the stage runs (its text leads with the stage's name); the finished line is written
over it.
"""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager


def on_terminal(stream=None) -> bool:
    """True when ``stream`` (default stderr) is a terminal."""
    stream = sys.stderr if stream is None else stream
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):       # closed, or not a file at all
        return False


def _in_notebook(stream) -> bool:
    """A running Jupyter kernel (not merely ipykernel imported, as ipywidgets does in a test)."""
    if stream is not sys.stderr or "IPython" not in sys.modules:
        return False
    try:
        from IPython import get_ipython
    except ImportError:
        return False
    shell = get_ipython()
    return shell is not None and type(shell).__name__ == "ZMQInteractiveShell"


def shows_bars(enabled: bool = True, stream=None) -> bool:
    stream = sys.stderr if stream is None else stream
    return bool(enabled) and (on_terminal(stream) or _in_notebook(stream))


def duration(ms: float) -> str:
    """312 ms, 3.2 s, 2 min 05 s: what a person reads at the end of a line."""
    if ms < 1000:
        return f"{ms:.0f} ms"
    if ms < 60_000:
        return f"{ms / 1000:.1f} s"
    minutes, seconds = divmod(int(round(ms / 1000)), 60)
    return f"{minutes} min {seconds:02d} s"


class NullBar:
    """tqdm's methods, doing nothing: what ``bar`` returns where nobody watches."""

    def __init__(self, total=None, **_kwargs):
        self.total, self.n = total, 0

    def update(self, n: int = 1) -> None:
        self.n += n

    def set_postfix_str(self, *_args, **_kwargs) -> None: ...

    def set_postfix(self, *_args, **_kwargs) -> None: ...

    def set_description(self, *_args, **_kwargs) -> None: ...

    def close(self) -> None: ...

    def write(self, text: str, file=None) -> None:
        """A message still gets out where no bar is drawn (tqdm.write's place)."""
        print(text, file=sys.stderr if file is None else file, flush=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def bar(total: int | None, desc: str, *, unit: str = "it", enabled: bool = True, stream=None,
        leave: bool = False, initial: int = 0, **kwargs):
    """A tqdm bar on stderr when it is watched (see the module docstring), else a NullBar."""
    stream = sys.stderr if stream is None else stream
    if not shows_bars(enabled, stream):
        out = NullBar(total)
        out.n = initial
        return out
    if _in_notebook(stream) and not on_terminal(stream):
        from tqdm.auto import tqdm
    else:
        from tqdm import tqdm
    return tqdm(total=total, desc=desc, unit=unit, file=stream, leave=leave, initial=initial,
                dynamic_ncols=True, **kwargs)


@contextmanager
def ticker(progress, total: int | None, desc: str, unit: str = "it"):
    """The bar a long loop ticks: the caller's own (anything with ``update``, e.g. a stage's
    ``ctx.bar``; left open for it to close), a fresh one when ``progress`` is True, or a NullBar."""
    if hasattr(progress, "update"):
        yield progress
        return
    b = bar(total, desc, unit=unit, enabled=bool(progress))
    try:
        yield b
    finally:
        b.close()


class StageLines:
    """"[prefix] name ... time" per stage, on ``stream`` (default stderr); silent when not ``enabled``."""

    def __init__(self, prefix: str, stream=None, enabled: bool = True):
        self.prefix = prefix
        self.stream = stream
        self.enabled = bool(enabled)
        self._current: tuple[str, float] | None = None

    @property
    def _out(self):
        return sys.stderr if self.stream is None else self.stream

    def _write(self, text: str) -> None:
        if self.enabled:
            self._out.write(text)
            self._out.flush()

    def start(self, name: str) -> None:
        self._current = (name, time.perf_counter())
        self._write(f"{self.prefix} {name} ... ")

    def end(self, name: str, ms: float | None = None) -> None:
        started = self._current[1] if self._current and self._current[0] == name else None
        if ms is None:
            ms = (time.perf_counter() - started) * 1e3 if started is not None else 0.0
        self._current = None
        if on_terminal(self._out):          # a bar may have drawn over the line: write it whole
            self._write(f"\r\033[K{self.prefix} {name} ... {duration(ms)}\n")
        else:
            self._write(f"{duration(ms)}\n")

    def fail(self, name: str) -> None:
        """End the open line of a stage that raised (the error follows on its own line)."""
        if self._current and self._current[0] == name:
            self._current = None
            self._write("failed\n")

    @contextmanager
    def stage(self, name: str):
        """start → the block → end with its time (or "failed" if it raises)."""
        self.start(name)
        try:
            yield self
        except BaseException:
            self.fail(name)
            raise
        self.end(name)

    def bar(self, total: int | None, what: str = "", unit: str = "it"):
        """A bar for the running stage, its text led by the stage's name."""
        name = self._current[0] if self._current else ""
        return bar(total, " ".join(x for x in (self.prefix, name, what) if x), unit=unit, stream=self._out,
                   enabled=self.enabled)
