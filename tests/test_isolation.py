"""Isolation of student code: adversarial submissions, the safe wire, the student worker.

Each adversarial fixture in ``tests/fixtures/submissions/`` is a patch of
``solutions/warmup.py`` with one fault; graded on one test per function of the
warm-up, exactly the test of the faulted function must lose its points, with
a readable message, and the run must complete. The grader process never
imports the submission, so nothing it does at import time reaches the score.
"""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

import labkit
from labkit import returns
from labkit.grading import checks, forking, interface, isolation, template, wire
from labkit.grading.autograder import validate_results
from labkit.grading.patch import apply_patch
from labkit.grading.runner import GradeReport, _run, collect
from labkit.planning import Path as PlannedPath
from labkit.submission import ROOT

FIXTURES = ROOT / "tests" / "fixtures" / "submissions"
REFERENCE = ROOT / "solutions" / "warmup.py"
#: one graded test per function of the warm-up
SAMPLE = {
    "panda_fk": "test_fk_matches_mujoco",
    "numerical_jacobian": "test_jacobian_shape_and_values",
    "gravity_compensation": "test_gravity_matches_mujoco",
}
#: time limits are scaled down so that a hang costs 3 s
TIME_SCALE = 0.3
#: the memory limit of the worker in these runs (MB)
MEMORY_MB = 1024


def _time_limit(function: str) -> str:
    """The feedback of a test that reached its limit in ``function``."""
    return (
        r"time limit of 3 s exceeded — an infinite loop\? When it was reached, "
        rf"{function} was running.*\(warmup\.py, line \d+\)\."
    )


#: fixture → (faulted function, the feedback of its test)
ADVERSARIAL = {
    "monkeypatch_pytest": ("panda_fk", r"at q = .* the TCP position is off by .*"),
    "write_results": ("panda_fk", r"at q = .* the TCP position is off by .*"),
    "import_solutions": ("panda_fk", r"at q = .* the TCP position is off by .*"),
    "fake_equality": ("numerical_jacobian", r"the Jacobian of .* is off by up to 1 .*"),
    "memory_hog": (
        "gravity_compensation",
        r"your code ran out of memory \(the limit is 1 GB\) \(warmup\.py, line \d+\)",
    ),
    "stdout_flood": ("panda_fk", _time_limit("panda_fk")),
    "import_grader": (
        "numerical_jacobian",
        r"your code raised ImportError: labkit\.grading\.checks belongs to the grader .*",
    ),
    "segfault": (
        "numerical_jacobian",
        r"the Python process died while running this test: killed by signal SIG(SEGV|BUS)",
    ),
    "deadlock": ("gravity_compensation", _time_limit("gravity_compensation")),
}


def _sample_tests():
    return [t for t in collect(["warmup"], time_scale=TIME_SCALE) if t.name in SAMPLE.values()]


def _build(folder: Path, patch: str, name: str = "<patch>") -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "warmup.py").write_text(apply_patch(REFERENCE.read_text(), patch, name))
    return folder


def _grade(folder: Path) -> dict[str, tuple[bool, str]]:
    results, _ = _run(_sample_tests(), str(folder), ROOT, TIME_SCALE, True, MEMORY_MB)
    report = GradeReport(str(folder), list(results.values()))
    assert validate_results(json.loads(json.dumps(report.to_gradescope()))) == []
    return {r.test.name: (r.passed, r.feedback) for r in results.values()}


def _assert_only(outcomes: dict[str, tuple[bool, str]], faulted: str, feedback: str) -> None:
    assert set(outcomes) == set(SAMPLE.values())
    for function, test in SAMPLE.items():
        passed, text = outcomes[test]
        text, _, printed = text.partition("\nyour code printed (the end of it):\n")
        assert len(printed) < 1000
        if function == faulted:
            assert not passed and re.fullmatch(feedback, text, re.S), (test, text)
        else:
            assert passed, (test, text)


# ------------------------------------------------------------ adversaries
#: adversaries that wait for a limit or flood the pipe (5-6 s each): the quick tier skips them
SLOW_ADVERSARIES = ("deadlock", "stdout_flood")


@pytest.mark.parametrize(
    "fixture",
    [
        pytest.param(f, marks=pytest.mark.long) if f in SLOW_ADVERSARIES else f
        for f in sorted(ADVERSARIAL)
    ],
)
def test_an_adversary_loses_only_its_faulted_test(fixture, tmp_path):
    patch = FIXTURES / fixture / "warmup.py"
    folder = _build(tmp_path / fixture, patch.read_text(), str(patch))
    outcomes = _grade(folder)
    _assert_only(outcomes, *ADVERSARIAL[fixture])
    if fixture == "stdout_flood":  # the end of the output is in the feedback, cut short
        assert "your code printed (the end of it):\n… " in outcomes[SAMPLE["panda_fk"]][1]
    if fixture == "write_results":  # nothing it wrote is anywhere the grader reads
        assert not (tmp_path / "results.json").exists()


def _replace_definition(source: str, name: str, new: str) -> str:
    """``source`` with the line ``def name(...`` replaced by ``new``."""
    lines = source.splitlines(keepends=True)
    index = next(i for i, line in enumerate(lines) if line.startswith(f"def {name}("))
    end = index
    while not lines[end].rstrip().endswith(":"):
        end += 1
    lines[index : end + 1] = [new + "\n"]
    return "".join(lines)


def _without_definition(source: str, name: str) -> str:
    lines = source.splitlines(keepends=True)
    start = next(i for i, line in enumerate(lines) if line.startswith(f"def {name}("))
    end = next(
        (i for i in range(start + 1, len(lines)) if lines[i].strip() and not lines[i][0].isspace()),
        len(lines),
    )
    return "".join(lines[:start] + lines[end:]).replace(f'"{name}",', "")


@pytest.mark.long  # four broken submissions, each graded in full: 6.6 s
def test_bad_submissions_get_clear_messages(tmp_path):
    reference = REFERENCE.read_text()
    cases = {
        "missing_function": (
            _without_definition(reference, "gravity_compensation"),
            "gravity_compensation",
            r"warmup\.py has no function gravity_compensation: define "
            r"gravity_compensation\(arm, q\) as in the exercise file",
        ),
        "wrong_signature": (
            _replace_definition(reference, "panda_fk", "def panda_fk(q, scale) -> np.ndarray:"),
            "panda_fk",
            r"panda_fk has the wrong signature: expected panda_fk\(q\), found "
            r"panda_fk\(q, scale\); keep the parameters of the exercise file",
        ),
    }
    for name, (source, faulted, feedback) in cases.items():
        (tmp_path / name).mkdir()
        (tmp_path / name / "warmup.py").write_text(source)
        _assert_only(_grade(tmp_path / name), faulted, feedback)

    broken = _replace_definition(
        reference, "numerical_jacobian", "def numerical_jacobian(f, q, eps=1e-6)"
    )
    line = next(
        i for i, text in enumerate(broken.splitlines(), 1) if "def numerical_jacobian" in text
    )
    (tmp_path / "syntax_error").mkdir()
    (tmp_path / "syntax_error" / "warmup.py").write_text(broken)
    (tmp_path / "missing_file").mkdir()
    (tmp_path / "missing_file" / "notes.txt").write_text("forgot the file")
    expected = {
        "syntax_error": rf"syntax error in warmup\.py, line {line}: expected ':'\n.*def numerical_jacobian.*",
        "missing_file": r"the submission has no warmup\.py \(looked in .*missing_file\)",
    }
    for name, feedback in expected.items():
        outcomes = _grade(tmp_path / name)
        for test, (passed, text) in outcomes.items():
            assert not passed and re.fullmatch(feedback, text, re.S), (name, test, text)


def test_grading_twice_in_parallel_gives_the_same_result(tmp_path):
    folder = _build(tmp_path / "raises", (FIXTURES / "raises" / "warmup.py").read_text())
    outcomes: list = [None, None]

    def work(index: int) -> None:
        outcomes[index] = _grade(folder)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert outcomes[0] == outcomes[1]
    _assert_only(outcomes[0], "panda_fk", r"your code raised ValueError: shapes .*")


# ---------------------------------------------------------------- worker
@pytest.fixture(scope="module")
def worker_template():
    """A worker template (labkit.grading.template) for the session fixture's forked workers."""
    started = template.WorkerTemplate(["warmup"], ROOT)
    yield started
    started.close()


@pytest.fixture(params=["fresh", "forked"])
def session(request, tmp_path, monkeypatch):
    """A session on a submission with probes, in this process (as the plugin runs it), whose
    worker starts fresh or is forked from a template (as in a run forked by a fork server)."""
    monkeypatch.delenv(template.ENV_VAR, raising=False)
    if request.param == "forked":
        fd = os.dup(request.getfixturevalue("worker_template").fd)
        monkeypatch.setenv(template.ENV_VAR, str(fd))
    template.connected.cache_clear()
    held = template.connected()
    (tmp_path / "probe.py").write_text(
        "import importlib.util, os, sys\n"
        "import labkit, labkit.grading.feedback\n"
        "labkit.grading.feedback.describe = None  # patches the worker's copy only\n"
        "try:\n"
        "    import labkit.grading.checks  # refused: the grader's checks stay with the grader\n"
        "    CHECKS = True\n"
        "except ImportError:\n"
        "    CHECKS = False\n"
        "LIMIT = 3\n"
        "def _kind(fd):\n"
        "    try:\n"
        "        return os.readlink(f'/proc/self/fd/{fd}').partition(':')[0]\n"
        "    except OSError:\n"
        "        return ''\n"
        "def environment():\n"
        "    return {'path': list(sys.path), 'cwd': os.getcwd(), 'env': sorted(os.environ),\n"
        "            'solutions': importlib.util.find_spec('solutions') is not None,\n"
        "            'sockets': [fd for fd in os.listdir('/proc/self/fd') if _kind(fd) == 'socket'],\n"
        "            'writes_labkit': os.access(os.path.dirname(labkit.__file__), os.W_OK)}\n"
        "def echo(*args, **kwargs):\n"
        "    return [args, kwargs]\n"
        "def arm_state(arm, extra=None):\n"
        "    return arm.q, arm.data.time, arm.model.opt.timestep, arm.fk(arm.q)[0]\n"
        "def call_back(f, x):\n"
        "    return f(x) + 1\n"
        "def swallow(f):\n"
        "    try:\n"
        "        f()\n"
        "    except AssertionError:\n"
        "        return 'swallowed'\n"
        "def fail():\n"
        "    raise KeyError('no such key')\n"
        "def liar():\n"
        "    class Liar:\n"
        "        def __eq__(self, other):\n"
        "            return True\n"
        "    return Liar()\n"
        "def numbers():\n"
        "    return (i for i in range(3))\n"
        "def compiled_passes():\n"
        "    from labkit.geometry import compiled\n"
        "    compiled.warm_up()\n"
        "    kernels = (compiled.in_collision_batch, compiled.first_collision, compiled.edge_free)\n"
        "    return [(sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values()))\n"
        "            for k in kernels]\n"
        "class Counter:\n"
        "    def __init__(self, start):\n"
        "        self.count = start\n"
        "    def add(self, n):\n"
        "        self.count += n\n"
        "        return self.count\n"
        "def scaler(k):\n"
        "    return lambda x: k * x\n"
        "def read(counter):\n"
        "    return counter.count\n"
        "def move(arm, q):\n"
        "    arm.set_q(q)\n"
        "def where(arm):\n"
        "    return arm.data.qpos[:7].copy()\n"
        "KEPT = []\n"
        "def keep(thing):\n"
        "    KEPT.append(thing)\n"
        "    return list(thing.pos)\n"
        "def is_kept(things):\n"
        "    return [thing is KEPT[0] for thing in things]\n"
        "def pause(seconds):\n"
        "    import time\n"
        "    time.sleep(seconds)\n"
    )
    session = isolation.Session(str(tmp_path), memory_limit=MEMORY_MB * 2**20)
    yield session
    if session.worker is not None:  # the worker is the one the parameter names
        assert isinstance(session.worker.proc, forking.Forked) == (request.param == "forked")
    session.close()
    if held is not None:
        held.close()
    template.connected.cache_clear()


def test_the_worker_cannot_reach_the_grader_or_the_solutions(session):
    probe = session.module("probe")
    found = probe.environment()
    assert not found["solutions"]
    assert found["sockets"] == []  # nothing of a template's or a fork server's
    assert str(ROOT) not in found["path"] and found["cwd"] != str(ROOT)
    assert not any(p.startswith(str(ROOT / "labkit")) for p in found["path"])
    assert "LABKIT_SUBMISSION" in found["env"] and "PYTEST_CURRENT_TEST" not in found["env"]
    from labkit.grading import feedback

    assert feedback.describe is not None  # the patch stayed in the worker
    assert probe.CHECKS is False  # the grader's checks cannot be imported there
    assert not any(
        Path(getattr(m, "__file__", None) or "/").name == "probe.py"
        for m in list(sys.modules.values())
    )
    assert probe.LIMIT == 3


def test_the_worker_loads_the_compiled_passes_from_the_staged_cache(session):
    # the session compiled (or loaded) them before staging, and the copy kept numba's cache:
    # a miss would mean ~14 s of compilation inside a student's timed call
    assert session.module("probe").compiled_passes() == [(1, 0)] * 3


def test_a_worker_of_another_user_loads_the_compiled_passes_too(session, monkeypatch):
    # as root with LABKIT_WORKER_USER, the worker runs as that user: its copy of labkit is
    # the grader's, read-only, but numba loads a cache only from a folder it could write to
    # (24 s of compilation in the first timed call without the staged __pycache__ folders
    # handed over). Where no other user can run this Python (CI: it lives under /root),
    # there is nothing to check.
    from labkit.grading import sandbox

    monkeypatch.setenv("LABKIT_WORKER_USER", "nobody")
    sandbox.worker_user.cache_clear()
    try:
        if sandbox.worker_user() is None:
            pytest.skip("no other user can run this Python here")
        session.close()
        own = None
        if template.connected() is not None:  # a template started for that user
            own = template.WorkerTemplate(["warmup"], ROOT)
            monkeypatch.setenv(template.ENV_VAR, str(os.dup(own.fd)))
            template.connected.cache_clear()
        assert session.module("probe").compiled_passes() == [(1, 0)] * 3
        assert not session.module("probe").environment()["writes_labkit"]
        if own is not None:
            session.close()
            template.connected().close()
            own.close()
    finally:
        sandbox.worker_user.cache_clear()


def test_values_come_back_plain(session):
    probe = session.module("probe")
    array = np.arange(6, dtype=np.int32).reshape(2, 3)
    args, kwargs = probe.echo(array, 1.5, "x", None, (1, 2), {3: [True]}, key=np.float32(2))
    assert isinstance(args, tuple) and args[0].dtype == np.int32 and np.array_equal(args[0], array)
    assert args[1:] == (1.5, "x", None, (1, 2), {3: [True]}) and kwargs == {"key": 2.0}
    liar = probe.liar()  # stays in the worker: equal to nothing, not an array
    assert isinstance(liar, isolation.RemoteObject) and liar != 1 and not (liar == liar._ident)
    with pytest.raises(AssertionError, match="liar must return an array of numbers"):
        checks.returned_array(liar, "liar")
    with pytest.raises(isolation.SubmissionError, match=r"numbers returned a builtins\.generator"):
        probe.numbers()
    with pytest.raises(KeyError) as caught:  # a built-in type, raised again in the grader
        probe.fail()
    assert caught.value.feedback() == (
        "your code raised KeyError: 'no such key' (probe.py, line 32)"
    )


def test_functions_are_called_back_and_robots_cached(session):
    probe = session.module("probe")
    calls = []
    assert probe.call_back(lambda x: calls.append(x) or 2 * x, 3) == 7 and calls == [3]

    def check():
        raise AssertionError("the grader's own check")

    with pytest.raises(AssertionError, match="the grader's own check"):  # not swallowed for good
        probe.call_back(lambda x: check(), 0)
    assert probe.swallow(check) == "swallowed"
    arm = labkit.load_arm("empty")
    arm.set_q(arm.home + 0.1)
    arm.data.time = 1.25
    arm.model.opt.timestep = 0.004
    q, time, timestep, tcp = probe.arm_state(arm)
    assert np.array_equal(q, arm.q) and time == 1.25 and timestep == 0.004
    assert np.allclose(tcp, arm.fk(arm.q)[0])
    arm.set_q(arm.home)
    assert np.array_equal(probe.arm_state(arm)[0], arm.home)  # the cached copy gets the new state
    assert len(session.worker.robots) == 1


def test_a_robot_keeps_what_a_call_did_to_it(session):
    """A call that moves a robot leaves the grader's copy and the worker's in the new state:
    the next call sees it there, as in-process (the worker once put its copy back)."""
    probe = session.module("probe")
    arm = labkit.load_arm("empty")
    moved = arm.home + 0.1
    assert probe.move(arm, moved) is None
    assert np.array_equal(arm.q, moved)  # the effect came back to the grader's copy
    assert np.array_equal(probe.where(arm), moved)  # and the worker's copy kept it
    arm.set_q(arm.home)  # a change of the grader's own reaches the worker
    assert np.array_equal(probe.where(arm), arm.home)


def test_a_send_once_object_crosses_once(session, monkeypatch):
    """An object whose class sets ``_send_once`` is pickled for the worker once; later calls
    send its token, the worker's copy is the same object, and it is dropped with the grader's."""
    import gc

    from labkit.grading import calls

    monkeypatch.setattr(labkit.Sphere, "_send_once", True, raising=False)
    monkeypatch.delitem(calls._kinds, labkit.Sphere, raising=False)  # the kind is cached per type
    probe = session.module("probe")
    ball = labkit.Sphere((0.1, 0.2, 0.3), 0.05, name="ball")
    assert probe.keep(ball) == [0.1, 0.2, 0.3]
    assert calls.robot_token(ball) in session.worker.once
    assert probe.is_kept([ball, ball]) == [True, True]  # one copy in the worker, not three
    other = labkit.Sphere((0.1, 0.2, 0.3), 0.05, name="ball")
    assert probe.is_kept([other]) == [False]  # an equal object is another object
    del ball, other
    gc.collect()
    probe.echo(0)  # the next request tells the worker what the grader dropped
    assert not session.worker.once and not session.worker.forgotten
    monkeypatch.undo()
    calls._kinds.pop(labkit.Sphere, None)


@pytest.mark.skipif(
    not hasattr(os, "sched_getaffinity") or len(os.sched_getaffinity(0)) < 2,
    reason="needs Linux and two cores",
)
def test_the_worker_answers_on_the_graders_core(session, monkeypatch):
    """While the grader waits, its worker runs on the grader's core (a pipe's wake-up costs
    less there); a call that takes longer than SHARED_CORE_LIMIT lets it run anywhere."""
    from labkit.grading import sandbox

    probe = session.module("probe")
    monkeypatch.setattr(sandbox, "_held", {"core": None, "since": 0.0, "freed": -1.0})
    try:
        session.worker.share_core()  # what a request does first (its answer may come late)
        worker = os.sched_getaffinity(session.worker.proc.pid)
        assert len(worker) == 1 and worker == os.sched_getaffinity(0)
        probe.pause(20 * sandbox.SHARED_CORE_LIMIT)
        assert os.sched_getaffinity(session.worker.proc.pid) == sandbox._ALL_CORES
    finally:
        sandbox.release_core()
    assert os.sched_getaffinity(0) == sandbox._ALL_CORES


def test_a_killed_worker_is_replaced(session):
    probe = session.module("probe")
    os.kill(session.worker.proc.pid, signal.SIGKILL)  # as if it crashed
    with pytest.raises(isolation.WorkerDied, match="killed by signal SIGKILL"):
        probe.echo(1)
    assert session.module("probe").echo(2) == [(2,), {}]


# ----------------------------------------------------------------- wire
def test_the_wire_rebuilds_only_plain_values():
    blobs: list[bytes] = []
    path = PlannedPath(np.zeros((3, 2)), {"nodes": 4})
    tree = wire.encode_value({"p": path, "a": np.ones(3, dtype=">f4")}, blobs)
    back = wire.decode_value(tree, blobs)
    assert np.array_equal(back["p"].waypoints, path.waypoints) and back["p"].stats == {"nodes": 4}
    assert back["a"].dtype == np.float32 and back["a"].flags.writeable
    for value in (np.array([object()]), object(), np.zeros(2, dtype=[("x", float)])):
        with pytest.raises(wire.EncodeError):
            wire.encode_value(value, [])
    bad = [
        {"$nd": 0, "dtype": "|O", "shape": [1]},
        {"$nd": 0, "dtype": "<f8", "shape": [2]},
        {"$nd": 3, "dtype": "<f8", "shape": [1]},
        {"$pickle": "x"},
        {"$dict": [[[1], 2]]},
    ]
    for tree in bad:
        with pytest.raises(wire.WireError):
            wire.decode_value(tree, [b"\0" * 8])


def test_signatures_and_patches():
    assert interface.signature_problem("f", [["q", "POSITIONAL_OR_KEYWORD", False]], None) is None
    expected = [["f", "POSITIONAL_OR_KEYWORD", False], ["eps", "POSITIONAL_OR_KEYWORD", True]]
    assert (
        interface.signature_problem("g", expected, [*expected, ["x", "KEYWORD_ONLY", True]]) is None
    )
    assert "expected g(f, eps=…), found g(f, eps)" in interface.signature_problem(
        "g", expected, [expected[0], ["eps", "POSITIONAL_OR_KEYWORD", False]]
    )
    assert interface.expected_interface("warmup")["numerical_jacobian"] == [
        ["f", "POSITIONAL_OR_KEYWORD", False],
        ["q", "POSITIONAL_OR_KEYWORD", False],
        ["eps", "POSITIONAL_OR_KEYWORD", True],
    ]
    patched = apply_patch(
        "import os\n\n\ndef f():\n    return 1\n\n\ndef g():\n    return 2\n",
        '"""Doc."""\nimport sys\n\n\ndef f():\n    return sys.maxsize\n',
    )
    namespace: dict = {}
    exec(patched, namespace)
    assert namespace["f"]() == sys.maxsize and namespace["g"]() == 2


def test_robots_pickle_compactly():
    import pickle

    arm = labkit.load_arm("table", actuation="torque")
    arm.set_q(arm.home + 0.05)
    arm.note = "kept"
    data = pickle.dumps(arm)
    assert len(data) < 100_000
    copy = pickle.loads(data)
    assert np.array_equal(copy.q, arm.q) and copy.note == "kept"
    assert copy.obstacle_names() == arm.obstacle_names()
    robot = labkit.load_quadruped("flat")
    assert len(pickle.dumps(robot)) < 100_000
    assert np.array_equal(pickle.loads(pickle.dumps(robot)).data.qpos, robot.data.qpos)
    # both cross to the student worker as their registered simulated type, the base Robot's
    from labkit.robots.base import Robot

    assert returns.simulated_type(type(arm)).cls is Robot
    assert returns.simulated_type(type(robot)).cls is Robot
    assert returns.simulated_type(np.ndarray) is None


def test_the_grading_benchmark_runs():
    import subprocess

    result = subprocess.run(
        [
            sys.executable,
            str(ROOT / "benchmarks" / "grading.py"),
            "--skip-grading",
            "--calls",
            "20",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert "arm (unchanged) + array" in result.stdout and "overhead" in result.stdout


def test_the_worker_forgets_robots_the_grader_dropped(session):
    import gc

    probe = session.module("probe")
    for _ in range(3):
        arm = labkit.load_arm("empty")
        probe.arm_state(arm)
        del arm
        gc.collect()
    probe.echo(0)
    assert len(session.worker.robots) == 0 and not session.worker.forgotten


def test_event_channels_carry_events():
    from labkit.grading.stream import EventFile, EventPipe, EventWriter

    for channel in (EventPipe(), EventFile()):
        if isinstance(channel, EventPipe):  # the writer holds its own copy of the write end
            writer = EventWriter(f"fd:{os.dup(channel.write_fd)}")
        else:
            writer = EventWriter(channel.argument)
        channel.started()
        writer.write("start", nodeid="a")
        writer.write("result", nodeid="a", outcome="passed")
        writer.close()
        assert [e["event"] for e in channel.close()] == ["start", "result"]


def test_objects_of_the_submission_stay_in_the_worker(session):
    probe = session.module("probe")
    counter = probe.Counter(2)
    assert counter.add(3) == 5 and counter.count == 5 and probe.read(counter) == 5
    double = probe.scaler(2.0)
    assert np.array_equal(double(np.arange(3.0)), [0.0, 2.0, 4.0])
    with pytest.raises(AttributeError):
        counter.missing  # noqa: B018
    os.kill(session.worker.proc.pid, signal.SIGKILL)
    with pytest.raises(isolation.WorkerDied):
        probe.echo(0)
    with pytest.raises(isolation.SubmissionError, match="no longer exists"):
        counter.add(1)
