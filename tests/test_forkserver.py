# labkit: instructor-only
"""labkit.grading.forkserver: a run forked from the server is the run a fresh process is."""

from __future__ import annotations

import json
import os
import signal
import sys
import textwrap
from pathlib import Path

import pytest

from labkit.grading import forking, forkserver
from labkit.grading.process import Child
from labkit.grading.runner import grade
from labkit.grading.stream import EventPipe
from labkit.submission import ROOT

pytestmark = pytest.mark.skipif(not forkserver.enabled(), reason="fork servers are Linux only")

#: a test that reports what its process is (to descriptor FD), then ends as END says: both in
#: $LABKIT_SUBMISSION (``FD:END``), which a run may set apart from its server
PROBE = textwrap.dedent(
    """
    import json, os, signal, sys, time
    import helper

    def test_probe():
        fds = sorted(int(f) for f in os.listdir("/proc/self/fd"))
        fds = [f for f in fds if os.path.exists(f"/proc/self/fd/{f}")]
        facts = {
            "argv": sys.argv[1:],
            "main": sys.modules["__main__"].__file__,
            "cwd": os.getcwd(),
            "path0": sys.path[0],
            "env": {k: v for k, v in os.environ.items() if k.startswith("LABKIT_")},
            "fds": fds,
            "stdin": os.readlink("/proc/self/fd/0"),
            "leader": os.getsid(0) == os.getpid() == os.getpgid(0),
            "flags": [sys.flags.dont_write_bytecode, sys.flags.hash_randomization],
            "helper": helper.VALUE,
        }
        fd, _, end = os.environ["LABKIT_SUBMISSION"].partition(":")
        os.write(int(fd), json.dumps(facts).encode())
        print("probe ran")
        if end == "exit":
            os._exit(3)
        if end == "segfault":
            os.kill(os.getpid(), signal.SIGSEGV)
        if end == "sleep":
            time.sleep(60)
    """
)


@pytest.fixture(scope="module")
def folder(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("forked")
    (root / "test_probe.py").write_text(PROBE)
    (root / "helper.py").write_text("VALUE = 42\n")
    return root


def _env(**extra) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTEST_", "LABKIT_"))}
    env.update(PYTEST_DISABLE_PLUGIN_AUTOLOAD="1", PYTHONDONTWRITEBYTECODE="1", **extra)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")])
    return env


def _run(folder: Path, server, end: str = "", kill: bool = False):
    """The probe's facts, exit code and output, run fresh (``server`` None) or forked."""
    pipe = EventPipe()
    command = [
        sys.executable,
        "-m",
        "pytest",
        "-q",
        "-s",
        "-p",
        "no:cacheprovider",
        "test_probe.py",
    ]
    env = _env(LABKIT_SUBMISSION=f"{pipe.write_fd}:{end}", LABKIT_ISOLATION="0")
    try:
        child = Child(
            command, cwd=folder, env=env, tail=10_000, pass_fds=[pipe.write_fd], server=server
        )
    finally:
        os.close(pipe.write_fd)
    forked = isinstance(child.proc, forking.Forked)
    if kill:
        while b"probe ran" not in b"".join(child.tail):
            assert child.proc.poll() is None, child.output()
        child.kill_group()
    code = child.finish(timeout=120)
    with os.fdopen(pipe.read_fd, "rb") as report:
        facts = json.loads(report.read() or b"{}")
    return facts, code, child.output(), forked


@pytest.fixture(scope="module")
def server(folder):
    server = forkserver.ForkServer([folder / "test_probe.py"], folder, _env())
    yield server
    server.close()


def test_a_forked_run_is_the_fresh_run(folder, server):
    assert server is not None and server.ready, server and server.error
    assert "helper" in server.preloaded
    fresh, code, output, forked = _run(folder, None)
    assert (code, forked) == (0, False), output
    same, code, output, forked = _run(folder, server)
    assert (code, forked) == (0, True), output
    assert same == fresh
    assert fresh["leader"] and fresh["stdin"] == os.devnull and fresh["helper"] == 42


@pytest.mark.parametrize(("end", "expected"), [("exit", 3), ("segfault", -signal.SIGSEGV)])
def test_a_forked_run_ends_as_the_fresh_run(folder, server, end, expected):
    codes = [_run(folder, s, end)[1:] for s in (None, server)]
    assert [(code, forked) for code, _, forked in codes] == [(expected, False), (expected, True)]


def test_a_killed_run_reports_its_signal(folder, server):
    facts, code, output, forked = _run(folder, server, "sleep", kill=True)
    assert (code, forked) == (-signal.SIGKILL, True), output


def test_the_server_takes_only_runs_it_can_be(folder, server):
    command = [sys.executable, "-m", "pytest", "test_probe.py"]
    assert server.accepts(command, folder, _env(LABKIT_SUBMISSION="other", LABKIT_ISOLATION="0"))
    assert not server.accepts(command, folder, _env(MUJOCO_GL="osmesa"))
    assert not server.accepts(command, folder.parent, _env())
    assert not server.accepts([sys.executable, "-c", "pass"], folder, _env())


def test_kept_servers_are_reused_and_stopped(folder):
    files = [folder / "test_probe.py"]
    with forkserver.kept():
        with forkserver.serving(files, folder, _env()) as first:
            pass
        with forkserver.serving(files, folder, _env(LABKIT_TIME_SCALE="2.0")) as second:
            assert second is first and first.ready
    assert not first.ready and first.child.proc.poll() is not None
    with forkserver.serving(files, folder, _env()) as alone:
        assert alone is not first
    assert not alone.ready


@pytest.mark.parametrize(
    ("helper", "reason"),
    [("import solutions\n", "imported solutions"), ("import no_such_module\n", "no_such_module")],
)
def test_a_preload_that_reaches_a_submission_or_fails_is_not_used(tmp_path, helper, reason):
    (tmp_path / "test_probe.py").write_text(PROBE)
    (tmp_path / "helper.py").write_text(helper)
    (tmp_path / "solutions").mkdir()
    (tmp_path / "solutions" / "__init__.py").write_text("")
    with forkserver.serving([tmp_path / "test_probe.py"], tmp_path, _env()) as server:
        assert server is None
    refused = forkserver.ForkServer([tmp_path / "test_probe.py"], tmp_path, _env())
    assert refused.error is not None and reason in refused.error and not refused.ready
    assert not _run(tmp_path, refused)[3]  # the run starts fresh instead


def test_the_preload_imports_the_modules_a_from_import_names(tmp_path, monkeypatch):
    """``from labkit import reactive`` after ``import labkit``: the graded potential-field
    runs imported labkit.reactive (and numba) themselves, 0.5 s each, while it was skipped."""
    (tmp_path / "probe_pkg").mkdir()
    (tmp_path / "probe_pkg" / "__init__.py").write_text("")
    (tmp_path / "probe_pkg" / "sub.py").write_text("")
    (tmp_path / "test_probe.py").write_text("import probe_pkg\nfrom probe_pkg import sub\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    for name in ("probe_pkg", "probe_pkg.sub"):
        monkeypatch.delitem(sys.modules, name, raising=False)
    # (this process has imported test files and a conftest: no name is refused here)
    imported = forking.preload([tmp_path / "test_probe.py"], refused=("no_such_name_",))
    assert imported == ["probe_pkg", "probe_pkg.sub"]
    assert "probe_pkg.sub" in sys.modules


def test_grading_forked_and_fresh_agree(monkeypatch):
    names = ["test_fk_matches_mujoco", "test_gravity_matches_mujoco"]
    reports = []
    for setting in ("1", "0"):
        monkeypatch.setenv("LABKIT_FORK_SERVER", setting)
        report = grade("exercises", ["warmup"], processes=1, select=names)
        reports.append([(r.test.name, r.passed, r.feedback) for r in report.results])
    assert reports[0] == reports[1] and len(reports[0]) == len(names)
    assert all("not implemented" in feedback for _, _, feedback in reports[0])
