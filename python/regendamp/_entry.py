"""The `regendamp` console script. Its first statement installs the Ctrl-C handler, before
anything heavy is imported, so that a Ctrl-C at startup ends with one line and 130."""

import signal
import threading

from .interrupts import at_startup

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, at_startup)


def main() -> None:
    from .cli import entry

    entry()
