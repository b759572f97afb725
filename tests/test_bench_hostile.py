"""The bench with careless flags and a killed process: Ray never starts open to the network,
unreachable clusters are an error not a hang, a finished run is never rewritten by another
configuration, and workers die with the bench (issue #19)."""

import json
import os
import signal
import socket
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from ovgrasp_studio.bench import ray_setup
from ovgrasp_studio.bench.executor import RayExecutor, make_executor
from ovgrasp_studio.bench.results import RUNS_DIR, ResultsFolder, new_out
from ovgrasp_studio.bench.suite import BenchConfig
from ovgrasp_studio.cli import build_parser, main
from ovgrasp_studio.errors import InvalidInputError, OvgraspError

TINY = BenchConfig(categories=("box", "mug"), trials_per_category=2,
                   pipeline=BenchConfig().pipeline_params(candidates=8, steps=3, n_views=2))


# --- Ray ---------------------------------------------------------------------------------
def test_a_local_ray_is_refused_without_an_explicit_opt_in(tmp_path, capsys):
    with pytest.raises(InvalidInputError, match="every network interface") as info:
        ray_setup.plan(None)
    assert "--ray-local" in info.value.hint and "--executor local" in info.value.hint
    out = tmp_path / "run"
    assert main(["bench", "run", "--executor", "ray", "--categories", "box", "--trials-per-category", "1",
                 "--out", str(out), "--store", str(tmp_path / "s")]) == 2
    assert "every network interface" in capsys.readouterr().err
    assert not out.exists()                                       # refused before any results folder


def test_an_opted_in_local_ray_gets_a_fresh_token_and_is_stopped():
    a, b = ray_setup.plan(None, allow_local=True), ray_setup.plan(None, allow_local=True)
    assert a.env["RAY_AUTH_MODE"] == "token" and len(a.env["RAY_AUTH_TOKEN"]) == 64
    assert a.env["RAY_AUTH_TOKEN"] != b.env["RAY_AUTH_TOKEN"]
    assert a.init["address"] == "local" and a.owns_cluster and not a.init["include_dashboard"]


def closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_ray_address_is_a_clear_error_within_the_timeout(tmp_path, capsys, monkeypatch):
    with pytest.raises(OvgraspError, match="cannot reach the Ray cluster"):
        ray_setup.plan(f"127.0.0.1:{closed_port()}")
    asked = []

    def black_hole(address, timeout):        # this sandbox's network accepts any TCP connect, so simulate one
        asked.append(timeout)
        raise TimeoutError("timed out")

    monkeypatch.setattr(socket, "create_connection", black_hole)
    with pytest.raises(OvgraspError, match="timed out after at most 0.5 s"):
        ray_setup.check_reachable("10.255.255.1:6379", timeout=0.5)
    assert asked == [0.5]
    monkeypatch.undo()
    assert ray_setup.plan("auto").init["address"] == "auto"        # left to Ray, which fails at once
    for bad in ("nonsense", "host:", "host:99999", ":6379"):
        with pytest.raises(InvalidInputError, match="not HOST:PORT"):
            ray_setup.parse_address(bad)
    assert ray_setup.parse_address("ray://[::1]:10001") == ("::1", 10001)
    assert main(["bench", "run", "--executor", "ray", "--ray-address", f"127.0.0.1:{closed_port()}",
                 "--out", str(tmp_path / "run"), "--store", str(tmp_path / "s")]) == 2
    assert "error: cannot reach the Ray cluster" in capsys.readouterr().err
    assert not (tmp_path / "run").exists()


class TinyServer:
    """A TCP server on 127.0.0.1 that is not Ray: it accepts, then says nothing ("silent"), sends
    garbage, hangs up, or sends an HTTP/2 SETTINGS frame and nothing more ("h2": it passes the
    protocol check, and Ray's own connect never finishes)."""

    ANSWERS = {"silent": None, "garbage": b"SSH-2.0-OpenSSH_9.6\r\n" + bytes(range(256)), "close": b"",
               "h2": bytes(3) + b"\x04" + bytes(5)}

    def __init__(self, mode: str):
        self.mode, self.held = mode, []
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.address = f"127.0.0.1:{self.sock.getsockname()[1]}"
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            answer = self.ANSWERS[self.mode]
            if answer == b"":
                conn.close()
                continue
            self.held.append(conn)
            if answer:
                conn.sendall(answer)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.sock.close()
        for conn in self.held:
            conn.close()


def test_a_port_that_answers_http2_passes_the_check():
    with TinyServer("h2") as server:
        plan = ray_setup.plan(server.address)
    assert not plan.owns_cluster and "RAY_AUTH_TOKEN" not in plan.env
    assert RayExecutor.__init__.__kwdefaults__["allow_local"] is False


@pytest.mark.parametrize("mode, why", [("silent", "accepts TCP but sent nothing within 1 s"),
                                       ("garbage", "not in HTTP/2"),
                                       ("close", "closed the connection without an answer")])
def test_a_port_that_accepts_tcp_but_is_not_ray_is_a_clear_error_in_bounded_time(tmp_path, capsys, monkeypatch,
                                                                                 mode, why):
    monkeypatch.setattr(ray_setup, "CONNECT_TIMEOUT_S", 1.0)
    with TinyServer(mode) as server:
        started = time.monotonic()
        code = main(["bench", "run", "--executor", "ray", "--ray-address", server.address, "--categories", "box",
                     "--trials-per-category", "1", "--out", str(tmp_path / "run"), "--store", str(tmp_path / "s")])
        seconds = time.monotonic() - started
    err = capsys.readouterr().err
    assert code == 2 and f"error: cannot reach the Ray cluster at {server.address}" in err and why in err, err
    assert "is not a Ray GCS" in err and seconds < 5
    assert not (tmp_path / "run").exists()                        # refused before any results folder


BOUNDED_BENCH = textwrap.dedent("""
    import sys
    from ovgrasp_studio.bench import ray_setup
    ray_setup.INIT_TIMEOUT_S = 3.0
    from ovgrasp_studio.cli import main
    raise SystemExit(main(["bench", "run", "--executor", "ray", "--ray-address", sys.argv[1], "--categories", "box",
                           "--trials-per-category", "1", "--out", sys.argv[2], "--store", sys.argv[3]]))
""")


@pytest.mark.slow
def test_a_port_that_speaks_http2_but_is_not_ray_ends_in_bounded_time(tmp_path):
    """Past the protocol check ray.init itself would wait 20 x 40 s for a GCS that never answers:
    the bench stops waiting after INIT_TIMEOUT_S, says so, and the process exits (end to end)."""
    pytest.importorskip("ray")
    with TinyServer("h2") as server:
        started = time.monotonic()
        proc = subprocess.run([sys.executable, "-c", BOUNDED_BENCH, server.address, str(tmp_path / "run"),
                               str(tmp_path / "s")], capture_output=True, text=True, timeout=120,
                              env=dict(os.environ, OMP_NUM_THREADS="1"))
        seconds = time.monotonic() - started
    assert proc.returncode == 2, proc.stderr[-2000:]
    # within the timeout, or at once when Ray's client refuses first (a token it does not have)
    assert f"error: Ray did not connect to {server.address}" in proc.stderr
    assert "Traceback" not in proc.stderr and seconds < 90


# --- flags ---------------------------------------------------------------------------------
@pytest.mark.parametrize("argv, text", [
    (["--workers", "0"], "--workers 0"),
    (["--workers", "-3"], "--workers -3"),
    (["--trials-per-category", "0"], "trials_per_category=0"),
    (["--seed", "-1"], "--seed -1"),
    (["--seed", "99999999999999999999"], "--seed"),
])
def test_careless_bench_flags_are_refused(tmp_path, capsys, argv, text):
    assert main(["bench", "run", "--out", str(tmp_path / "run"), "--store", str(tmp_path / "s"), *argv]) == 2
    assert text in capsys.readouterr().err
    assert not (tmp_path / "run").exists()
    with pytest.raises(InvalidInputError):
        make_executor("local", workers=0)


# --- the results folder ----------------------------------------------------------------------
def test_the_default_out_is_a_new_folder_never_the_committed_results(tmp_path, monkeypatch):
    assert build_parser().parse_args(["bench", "run"]).out is None
    monkeypatch.chdir(tmp_path)
    first = new_out(0)
    assert first.parent == RUNS_DIR and "benchmarks" not in first.parts
    first.mkdir(parents=True)
    assert new_out(0) != first


@pytest.mark.parametrize("change", [
    {"categories": ("box",)},                         # fewer categories
    {"trials_per_category": 1},                       # fewer trials
    {"suites": ("seen", "unseen")},                   # fewer suites
])
def test_another_configuration_never_rewrites_a_run(tmp_path, change):
    out, store = tmp_path / "run", tmp_path / "s"
    folder = ResultsFolder.for_run(out, TINY, store, command="ovgrasp-studio bench run --out run",
                                   machine={"date": "now"})
    folder.finish()
    folder.release()
    before = (out / "run.json").read_bytes()
    other = BenchConfig.from_dict(TINY.to_dict() | change)
    with pytest.raises(InvalidInputError, match="another configuration") as info:
        ResultsFolder.for_run(out, other, store, command="x", machine={"date": "later"})
    assert "new --out" in info.value.hint and "ovgrasp-studio bench run --out run" in info.value.hint
    assert (out / "run.json").read_bytes() == before
    again = ResultsFolder.for_run(out, TINY, store, command="y", machine={"date": "later"})   # the same: resumes
    again.release()
    assert json.loads((out / "run.json").read_text())["resumed"] == 1
    more = BenchConfig.from_dict(TINY.to_dict() | {"trials_per_category": 3})     # only adds trials: extends it
    grown = ResultsFolder.for_run(out, more, store, command="z", machine={"date": "later"})
    grown.release()
    run = json.loads((out / "run.json").read_text())
    assert run["resumed"] == 2 and run["config"]["trials_per_category"] == 3 and run["status"] == "running"


# --- processes end with the bench ---------------------------------------------------------------
PARENT = textwrap.dedent("""
    import sys
    from ovgrasp_studio.bench.executor import LocalExecutor
    from test_bench_hostile import sleepy_trial
    for record in LocalExecutor(workers=1).map([{"id": "slow", "pidfile": sys.argv[1]}], "/tmp/s", sleepy_trial):
        pass
""")


def sleepy_trial(spec, store_root):
    Path(spec["pidfile"]).write_text(str(os.getpid()))
    time.sleep(120)
    return {"trial": spec["id"], "status": "ok"}


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    stat = Path(f"/proc/{pid}/stat")
    return not (stat.exists() and stat.read_text().split(") ")[-1].startswith("Z"))


@pytest.mark.slow
def test_a_killed_bench_leaves_no_worker_running(tmp_path):
    pidfile = tmp_path / "worker.pid"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")]))
    parent = subprocess.Popen([sys.executable, "-c", PARENT, str(pidfile)], env=env)
    try:
        deadline = time.monotonic() + 120
        while not pidfile.exists() or not pidfile.read_text():
            assert time.monotonic() < deadline and parent.poll() is None, "the worker never started"
            time.sleep(0.2)
        worker = int(pidfile.read_text())
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        deadline = time.monotonic() + 10
        while _alive(worker) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not _alive(worker), "the worker outlived the killed bench"
    finally:
        if parent.poll() is None:
            parent.kill()


def test_the_reaper_ends_every_process_of_this_runs_ray_when_the_bench_dies():
    """Ray's agents outlive a `kill -9` of the driver and ignore SIGTERM (seen here with Ray 2.61):
    the reaper kills whatever carries this run's token once the bench's pipe closes."""
    mark, other = ray_setup.plan(None, allow_local=True).env[ray_setup.RUN_MARK], "f" * 16
    sleeper = [sys.executable, "-c", "import signal, time; signal.signal(signal.SIGTERM, signal.SIG_IGN); "
                                     "time.sleep(120)"]
    ours = subprocess.Popen(sleeper, env=dict(os.environ, **{ray_setup.RUN_MARK: mark}), start_new_session=True)
    theirs = subprocess.Popen(sleeper, env=dict(os.environ, **{ray_setup.RUN_MARK: other}), start_new_session=True)
    try:
        reaper = ray_setup.start_reaper(mark)
        time.sleep(0.5)
        assert ours.poll() is None                      # nothing is swept while the bench lives
        reaper.stdin.close()                            # what the kernel does when the bench dies
        assert ours.wait(timeout=15) == -signal.SIGKILL
        reaper.wait(timeout=40)
        assert theirs.poll() is None                    # another run's processes are left alone
    finally:
        for p in (ours, theirs):
            if p.poll() is None:
                p.kill()
                p.wait()


@pytest.mark.parametrize("plant", ["trials folder", "trial file", "run file"])
def test_a_results_folder_is_never_written_through_a_planted_link(tmp_path, plant):
    """A results folder received from someone else: trials/ -> elsewhere, a trial file or
    run.json -> a file of the user's; the write is refused and the target is untouched."""
    out, store, elsewhere = tmp_path / "run", tmp_path / "s", tmp_path / "elsewhere"
    elsewhere.mkdir()
    victim = elsewhere / "victim.txt"
    victim.write_text("keep me")
    folder = ResultsFolder.for_run(out, TINY, store, command="x", machine={"date": "now"})
    try:
        if plant == "trials folder":
            (out / "trials").symlink_to(elsewhere, target_is_directory=True)
            target = elsewhere / "t1.json"
        else:
            link = out / ("trials/t1.json" if plant == "trial file" else "run.json")
            link.parent.mkdir(exist_ok=True)
            link.unlink(missing_ok=True)
            link.symlink_to(victim)
            target = victim
        with pytest.raises(OvgraspError):
            if plant == "run file":
                folder.save_run()
            else:
                folder.save_trial({"trial": "t1", "status": "ok"})
        assert victim.read_text() == "keep me" and (target == victim or not target.exists())
    finally:
        folder.release()
