"""
A test-only pause of a replay at a progress line: its stderr stops its process (SIGSTOP).

`PauseAt` wraps the stream the replay prints its progress to (``  replay:  60% (...)``):
once it has written and flushed the first line of ``percent`` % or more, the process stops
itself; the test waits for the stop (``waitpid`` with ``WUNTRACED``), sends its signal and
continues the process (SIGCONT).  Nothing then depends on how fast the replay runs.
"""

import os
import re
import signal

PROGRESS = re.compile(r'replay: +(\d+)%')


class PauseAt:
    """A stream that stops this process once it has written a progress line (see above)."""

    def __init__(self, stream, percent):
        self.stream, self.percent = stream, percent

    def write(self, text):
        """Write ``text``; stop this process after the progress line asked for."""
        n = self.stream.write(text)
        if self.percent is not None and any(int(m) >= self.percent
                                            for m in PROGRESS.findall(text)):
            self.percent = None
            self.stream.flush()
            os.kill(os.getpid(), signal.SIGSTOP)
        return n

    def __getattr__(self, name):
        return getattr(self.stream, name)
