"""The console command leaves without the interpreter's teardown (cli.program), and loses nothing by it:
the exit status, stdout without a final newline, atexit handlers, non-daemon threads."""

import json
import subprocess
import sys
import textwrap

import pytest


def _program(tmp_path, body: str) -> subprocess.CompletedProcess:
    """cli.program() in a fresh interpreter, with main() replaced by ``body``'s."""
    script = "\n".join([
        "import atexit, sys, threading, time",
        "import ovgrasp_studio.cli as cli",
        f"OUT = {str(tmp_path)!r}",
        "def main():",
        textwrap.indent(textwrap.dedent(body).strip(), "    "),
        "cli.main = main",
        "cli.program()",
    ])
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=60)


def test_handlers_threads_and_unterminated_output_survive_the_fast_exit(tmp_path):
    done = _program(tmp_path, """
        atexit.register(lambda: open(OUT + "/atexit", "w").write("ran"))
        def late():
            time.sleep(0.3)
            open(OUT + "/thread", "w").write("ran")
        threading.Thread(target=late).start()
        print("no newline at the end", end="")
        return 3
    """)
    assert done.returncode == 3
    assert done.stdout == "no newline at the end"
    assert (tmp_path / "atexit").read_text() == "ran" and (tmp_path / "thread").read_text() == "ran"


def test_handlers_registered_by_the_verbs_imports_run_too(tmp_path):
    # logging registers its shutdown when cli's verbs first import it: it flushes this buffer
    done = _program(tmp_path, """
        import logging, logging.handlers
        target = logging.FileHandler(OUT + "/log")
        log = logging.getLogger("buffered")
        log.addHandler(logging.handlers.MemoryHandler(capacity=100, target=target))
        log.warning("kept until shutdown")
        return 0
    """)
    assert done.returncode == 0 and "kept until shutdown" in (tmp_path / "log").read_text()


@pytest.mark.parametrize("body, status", [("raise RuntimeError('boom')", 1), ("sys.exit(2)", 2),
                                          ("sys.exit(None)", 0), ("sys.exit('a message')", 1)])
def test_the_exit_status_is_what_python_would_give(tmp_path, body, status):
    done = _program(tmp_path, body)
    assert done.returncode == status
    if status == 1:
        assert "boom" in done.stderr or "a message" in done.stderr


def test_the_real_command_exits_with_its_status_and_whole_output():
    ok = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", "parse", "grasp the mug by its handle", "--json"],
                        capture_output=True, text=True, timeout=120)
    assert ok.returncode == 0 and json.loads(ok.stdout)["part"] == "handle"
    bad = subprocess.run([sys.executable, "-m", "ovgrasp_studio.cli", "parse", "--no-such-flag"],
                         capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "error:" in bad.stderr
