"""``python -m optimizer.cli``: the ``mcsynth`` command."""

import os
import signal
import sys

if __name__ == "__main__":  # a Ctrl-C before main() runs: one line, no traceback
    signal.signal(signal.SIGINT, lambda *_: (sys.stderr.write("mcsynth: interrupted\n"), os._exit(130)))

from optimizer.cli.main import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
