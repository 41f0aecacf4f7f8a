"""``python -m psoviz``: the ``psoviz`` program."""

import os
import sys

from .launch import EXIT_INTERRUPTED, main

try:
    main()
except SystemExit as done:
    if done.code != EXIT_INTERRUPTED:
        raise
    # Run with -m, CPython turns an exit after a KeyboardInterrupt that was caught deep in an
    # import (measured: about half of the interrupts that land while scipy loads) into death by
    # SIGINT. Everything is closed by now (the handlers ran), so leave with the code itself.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(EXIT_INTERRUPTED)
