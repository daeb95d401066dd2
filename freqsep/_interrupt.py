"""Ctrl-C for the ``freqsep`` command: exit 130 with one line, in any phase, never a traceback.

:class:`Interrupts` is a context manager around one command (``freqsep.cli.main``)::

    with Interrupts(command=argv is None) as intr:
        try:
            status = run_the_command()
            return intr.stopped() if intr.interrupted else status
        except KeyboardInterrupt:
            return intr.stopped()

Behaviour: the first SIGINT raises KeyboardInterrupt, later ones do nothing; one that library
code swallows (in a finalizer or a C callback) is raised again, and any exception that escapes
after a SIGINT counts as the interrupt (the caller checks :attr:`Interrupts.interrupted`). Run as
the command (``command`` true), a watchdog thread ends the process if it has not stopped 0.4 s
after the SIGINT; inside Numba's compiler or cache loader the KeyboardInterrupt is not raised at
all (raised inside one of its C callbacks it can leave a broken function behind, then a
segfault), the watchdog ends the process instead. SIGINT is ignored once the command is done, so
one arriving while the process exits prints nothing. A compiled call that holds the GIL (a Numba
kernel) is interrupted only when it returns. :meth:`Interrupts.stopped` prints
``freqsep: interrupted`` once (after a newline if a progress bar is on the line) and returns 130;
run as the command, it ends the process there with status 130 once the standard streams are
flushed: the command's own clean-up (files, a sweep's workers) has run as the interrupt unwound
it, and the interpreter's teardown (0.2-0.4 s with Numba, SciPy and Dask loaded) would only
delay the exit the user asked for.
"""

from __future__ import annotations

import _thread
import os
import signal
import sys
import threading
import time

STATUS = 130
"""Exit status of an interrupted command (128 + SIGINT)."""


class LineTracker:
    """sys.stderr, remembering whether what was written so far ends a line."""

    def __init__(self, stream):
        self.stream, self.at_line_start = stream, True

    def write(self, text):
        if text:
            self.at_line_start = text.endswith("\n")
        return self.stream.write(text)

    def __getattr__(self, name):
        return getattr(self.stream, name)


def _in_numba(frame) -> bool:
    while frame is not None:
        if frame.f_globals.get("__name__", "").startswith(("numba.", "llvmlite.")):
            return True
        frame = frame.f_back
    return False


class Interrupts:
    """SIGINT handling for one command; see the module docstring."""

    def __init__(self, command: bool) -> None:
        self.command = command
        self.err = LineTracker(sys.stderr)
        self._interrupted, self._done = threading.Event(), threading.Event()  # a SIGINT came
        self._pending, self._raised = threading.Event(), threading.Event()  # not raised; raised
        self._said = threading.Lock()
        self._wakeup: tuple[int, int] | None = None
        self._main_thread = False
        self._old_hook = sys.unraisablehook
        self._old_sigint = None

    @property
    def interrupted(self) -> bool:
        """Whether a SIGINT arrived during the command."""
        return self._interrupted.is_set()

    # -- reporting ---------------------------------------------------------------------------
    def _say(self, raw: bool = False) -> None:
        if not self._said.acquire(blocking=False):
            return
        err = self.err
        text = ("" if err.at_line_start else "\n") + "freqsep: interrupted\n"
        try:
            if raw:  # from the watchdog: no Python-level buffer (its lock may be held)
                os.write(err.stream.fileno(), text.encode())
            else:
                err.stream.write(text)
                err.stream.flush()
        except (OSError, ValueError, AttributeError):
            pass

    def stopped(self) -> int:
        """Say ``freqsep: interrupted`` (once) and return the exit status 130; as the command,
        end the process with it instead (see the module docstring)."""
        self._say()
        for stream in (sys.stdout, self.err.stream):
            try:
                stream.flush()
            except (OSError, ValueError, AttributeError):
                pass
        if self.command and self._main_thread:
            os._exit(STATUS)
        return STATUS

    # -- handlers ----------------------------------------------------------------------------
    def _on_sigint(self, signum, frame):
        if self._raised.is_set() and not self._pending.is_set():
            return  # another Ctrl-C while stopping
        self._interrupted.set()
        self._pending.set()
        if self._wakeup is not None and _in_numba(frame):
            return  # the watchdog signals again until it lands outside Numba, or ends the process
        self._pending.clear()
        self._raised.set()
        raise KeyboardInterrupt

    def _unraisable(self, info) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt):  # swallowed where it was raised
            self._pending.set()
            _thread.interrupt_main(signal.SIGINT)
        else:
            self._old_hook(info)

    def _watchdog(self, fd: int) -> None:
        try:
            while True:
                data = os.read(fd, 64)  # signal numbers, from the C-level handler
                if not data:  # closed: the command is done
                    os.close(fd)
                    return
                if signal.SIGINT in data:  # fd stays open: interrupt_main() writes to it too
                    break
        except OSError:
            return
        deadline = time.monotonic() + 0.4
        while not self._done.wait(0.02):
            if time.monotonic() > deadline:
                self._say(raw=True)
                os._exit(STATUS)
            if self._pending.is_set():
                _thread.interrupt_main(signal.SIGINT)

    # -- context -----------------------------------------------------------------------------
    def __enter__(self) -> Interrupts:
        self._old_hook = sys.unraisablehook
        self._main_thread = threading.current_thread() is threading.main_thread()  # else: none
        if not self._main_thread:
            return self
        self._old_sigint = signal.getsignal(signal.SIGINT)
        sys.stderr, sys.unraisablehook = self.err, self._unraisable
        signal.signal(signal.SIGINT, self._on_sigint)
        if self.command:
            r, w = os.pipe()
            try:
                os.set_blocking(w, False)
                self._wakeup = (w, signal.set_wakeup_fd(w, warn_on_full_buffer=False))
            except (OSError, ValueError):  # (Windows wants a socket): no watchdog
                os.close(r)
                os.close(w)
            else:
                threading.Thread(target=self._watchdog, args=(r,), daemon=True).start()
        return self

    def __exit__(self, *exc) -> None:
        if not self._interrupted.is_set():
            self._done.set()
        if self._main_thread:
            if sys.stderr is self.err:
                sys.stderr = self.err.stream
            sys.unraisablehook = self._old_hook
            signal.signal(signal.SIGINT, signal.SIG_IGN if self.command else self._old_sigint)
            if self._wakeup is not None:
                signal.set_wakeup_fd(self._wakeup[1])
                os.close(self._wakeup[0])
