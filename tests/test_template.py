"""labkit.grading.template: a worker forked from the template is the worker a fresh start
gives (the isolation tests run each worker test both ways), it dies with its grader, and
where the template is gone the workers start fresh."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

from labkit.grading import forking, isolation, template
from labkit.submission import ROOT

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux"), reason="worker templates are Linux only"
)

PROBE = (
    "import pathlib, time\n"
    "def pause(seconds):\n"
    "    pathlib.Path('paused').touch()  # in the worker's home: the grader may be killed now\n"
    "    while True:\n"
    "        time.sleep(seconds)\n"
    "def echo(x):\n"
    "    return x\n"
)
#: a grader that starts a worker, prints its pid and home, and waits on an endless call
GRADER = textwrap.dedent(
    """
    import sys
    from labkit.grading import isolation
    session = isolation.Session(sys.argv[1])
    session.start()
    print(session.worker.proc.pid, session.staging.home, flush=True)
    session.module("probe").pause(1)
    """
)


@pytest.fixture(scope="module")
def started():
    worker_template = template.WorkerTemplate(["warmup"], ROOT)
    yield worker_template
    worker_template.close()


def _gone(pid: int, limit: float = 30.0) -> bool:
    """Whether process ``pid`` has exited within ``limit`` s (a liveness bound, not a timing)."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return True
        with open(f"/proc/{pid}/stat") as stat:  # a zombie has exited: its parent reaps it
            if stat.read().rpartition(")")[2].split()[0] == "Z":
                return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("kind", ["fresh", "forked"])
def test_a_worker_in_an_endless_call_dies_with_its_grader(kind, started, tmp_path):
    # a fresh worker is the grader's child (PR_SET_PDEATHSIG); a forked one the template's,
    # which kills it when the grader's end of its status socket closes
    (tmp_path / "probe.py").write_text(PROBE)
    env = {k: v for k, v in os.environ.items() if k != template.ENV_VAR}
    fds = []
    if kind == "forked":
        fds = [os.dup(started.fd)]
        env[template.ENV_VAR] = str(fds[0])
    grader = subprocess.Popen(
        [sys.executable, "-c", GRADER, str(tmp_path)],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        pass_fds=fds,
        text=True,
    )
    for fd in fds:
        os.close(fd)
    pid, home = grader.stdout.readline().split()
    while grader.poll() is None and not os.path.exists(os.path.join(home, "paused")):
        time.sleep(0.02)
    assert grader.poll() is None, "the grader ended before its worker was in the call"
    grader.send_signal(signal.SIGKILL)
    grader.wait()
    assert _gone(int(pid)), f"the {kind} worker outlived its grader"


def test_where_the_template_is_gone_the_workers_start_fresh(tmp_path, monkeypatch):
    (tmp_path / "probe.py").write_text(PROBE)
    gone = template.WorkerTemplate(["warmup"], ROOT)
    gone.process.kill()
    gone.process.wait()
    monkeypatch.setenv(template.ENV_VAR, str(os.dup(gone.fd)))
    template.connected.cache_clear()
    session = isolation.Session(str(tmp_path))
    try:
        assert session.module("probe").echo(3) == 3
        assert not isinstance(session.worker.proc, forking.Forked)
        assert template.connected().broken  # and the next workers do not ask it again
    finally:
        session.close()
        template.connected().close()
        template.connected.cache_clear()
        gone.close()


def test_a_forked_worker_is_one_of_the_template(started, tmp_path, monkeypatch):
    (tmp_path / "probe.py").write_text(PROBE)
    monkeypatch.setenv(template.ENV_VAR, str(os.dup(started.fd)))
    template.connected.cache_clear()
    session = isolation.Session(str(tmp_path))
    try:
        assert session.module("probe").echo([1, 2]) == [1, 2]
        worker = session.worker.proc
        assert isinstance(worker, forking.Forked)
        with open(f"/proc/{worker.pid}/stat") as stat:
            fields = stat.read().rpartition(")")[2].split()
        assert int(fields[1]) == started.process.pid  # its parent is the template
        assert int(fields[3]) == worker.pid  # it leads a session of its own
        assert not session.staging.lib.exists()  # no copy of labkit of its own
    finally:
        session.close()
        template.connected().close()
        template.connected.cache_clear()


def test_a_descriptor_that_is_no_socket_is_no_template(monkeypatch):
    # a number inherited from elsewhere (the runner drops the variable from the runs it
    # starts; a process started by hand may still carry one) names no template
    read, write = os.pipe()
    try:
        for value in (str(read), "999", "x"):
            monkeypatch.setenv(template.ENV_VAR, value)
            template.connected.cache_clear()
            assert template.connected() is None
    finally:
        os.close(read)
        os.close(write)
        template.connected.cache_clear()


def test_only_a_kept_fork_server_starts_a_template():
    from labkit.grading import forkserver, pytest_runs

    files = pytest_runs.graded_files(["warmup"], ROOT)
    env = pytest_runs.environment(None, 1.0)
    with forkserver.serving(files, ROOT, env) as server:
        assert server is not None and not server.template  # one grading: fresh workers
    with forkserver.kept(), forkserver.serving(files, ROOT, env) as server:
        assert server is not None and server.template
