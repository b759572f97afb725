"""`python -m ovgrasp_studio.cli ...`, as the tests and the bench's subprocesses call it."""

from ovgrasp_studio.cli import program

program()
