"""`python -m ovgrasp_studio.cli ...`, as the tests and the bench's subprocesses call it."""

import sys

from ovgrasp_studio.cli import main

sys.exit(main())
