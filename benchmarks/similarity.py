"""The similarity report's threshold, measured on the repository's own material.

``labkit grade-all --similarity`` (:mod:`labkit.grading.similarity`) reports a pair of
submissions when the files, or one function of them, score at or above a threshold.
This script scores pairs whose answer is known.

Files:

- **similar** (must be reported):
  - *renamed copies*: each reference ``solutions/<topic>.py`` against
    :func:`~labkit.grading.similarity.disguise` of itself (every local variable renamed,
    the functions in reverse order, reformatted);
  - *wrong answers of one topic*: ``tests/fixtures/wrong/<topic>/*.py`` are patches of the
    reference (one or two functions replaced each), so every two of them share the rest;
- **dissimilar** (must not be):
  - *different topics*: every two references, compared as if they were one topic's files
    (both topics' stubs taken out);
  - *stub vs reference*: ``exercises/<topic>.py`` against ``solutions/<topic>.py``.

Functions (a wrong answer's replacement of a function against the reference's, classed by
the ``difflib`` ratio of their lines, which knows nothing of the fingerprints):

- *edited copies* (ratio >= 0.9: the reference with a line or two changed): similar;
- *rewrites* (ratio < 0.3: the same task written again by someone else): dissimilar, the
  closest thing here to two students' independent solutions;
- *unrelated* (every two functions of different topics): dissimilar.

It prints each group's distribution (min, quartiles, max), how many pairs the threshold
reports, and its margins, for the default ``K`` and ``WINDOW`` or others::

    python benchmarks/similarity.py
    python benchmarks/similarity.py --k 8 12 16 --window 1 4
"""

from __future__ import annotations

import argparse
import ast
import difflib
import itertools
import statistics
import time

from labkit.grading import similarity
from labkit.grading.patch import apply_patch
from labkit.grading.runner import graded_topics
from labkit.grading.wrong_answers import load
from labkit.submission import ROOT


def _reference(topic: str) -> str:
    return (ROOT / "solutions" / f"{topic}.py").read_text()


def _wrong_answers(topic: str) -> dict[str, tuple[str, list[str]]]:
    """name -> (the wrong answer's whole file, the functions its patch replaces)."""
    reference = _reference(topic)
    found = {}
    for answer in load(topic):
        patch = answer.path.read_text()
        names = [n.name for n in ast.parse(patch).body if isinstance(n, ast.FunctionDef)]
        found[answer.name] = (apply_patch(reference, patch, str(answer.path)), names)
    return found


def _lines(source: str, name: str) -> list[str]:
    """Function ``name`` of ``source``, unparsed (one formatting), without its docstring."""
    for node in ast.parse(source).body:
        if isinstance(node, ast.FunctionDef) and node.name == name:
            if len(node.body) > 1 and isinstance(node.body[0], ast.Expr):
                node.body = node.body[1:]
            return ast.unparse(node).splitlines()
    return []


def _jaccard(a: frozenset[int], b: frozenset[int]) -> float:
    return len(a & b) / len(a | b) if a | b else 0.0


Groups = dict[str, list[tuple[str, float, bool]]]


def measure(k: int, window: int, threshold: float) -> tuple[Groups, Groups]:
    """Files and functions: group -> [(pair, score, reported)]."""
    topics = graded_topics()
    stubs = {t: similarity.skeleton(t, k=k) for t in topics}

    def prints(source: str, stub: frozenset[int]) -> similarity.Fingerprint:
        return similarity.fingerprint(source, stub, k=k, window=window)

    def judged(label: str, a: similarity.Fingerprint, b: similarity.Fingerprint):
        score = similarity.similarity(a, b)
        return (
            label,
            score,
            score >= threshold or bool(similarity.matching_functions(a, b, threshold)),
        )

    files: Groups = {g: [] for g in ("renamed copies", "wrong answers")}
    files |= {g: [] for g in ("different topics", "stub vs reference")}
    functions: Groups = {"edited copies": [], "rewrites": [], "unrelated": []}
    references = {t: prints(_reference(t), stubs[t]) for t in topics}
    for topic in topics:
        reference, stub = _reference(topic), stubs[topic]
        copy = prints(similarity.disguise(reference), stub)
        files["renamed copies"].append(judged(topic, references[topic], copy))
        answers = {
            n: (prints(text, stub), names) for n, (text, names) in _wrong_answers(topic).items()
        }
        for (a, (first, _)), (b, (second, _)) in itertools.combinations(sorted(answers.items()), 2):
            files["wrong answers"].append(judged(f"{topic}: {a} / {b}", first, second))
        exercise = prints((ROOT / "exercises" / f"{topic}.py").read_text(), stub)
        files["stub vs reference"].append(judged(topic, exercise, references[topic]))
        texts = _wrong_answers(topic)
        for name, (found, names) in answers.items():
            for function in names:
                mine = found.units.get(function, frozenset())
                theirs = references[topic].units.get(function, frozenset())
                if min(len(mine), len(theirs)) < similarity.MIN_FUNCTION:
                    continue
                ratio = difflib.SequenceMatcher(
                    None, _lines(reference, function), _lines(texts[name][0], function)
                ).ratio()
                group = "edited copies" if ratio >= 0.9 else "rewrites" if ratio < 0.3 else None
                if group:
                    score = _jaccard(mine, theirs)
                    functions[group].append(
                        (f"{topic}/{name}: {function}", score, score >= threshold)
                    )
    for first, second in itertools.combinations(topics, 2):
        both = stubs[first] | stubs[second]
        a, b = prints(_reference(first), both), prints(_reference(second), both)
        files["different topics"].append(judged(f"{first} / {second}", a, b))
        for x, mine in references[first].units.items():
            for y, theirs in references[second].units.items():
                if min(len(mine), len(theirs)) >= similarity.MIN_FUNCTION:
                    score = _jaccard(mine, theirs)
                    functions["unrelated"].append(
                        (f"{first}.{x} / {second}.{y}", score, score >= threshold)
                    )
    return files, functions


def _quartiles(values: list[float]) -> str:
    if len(values) < 2:
        return f"{values[0]:.2f}" if values else "-"
    q1, q2, q3 = statistics.quantiles(values, n=4, method="inclusive")
    return (
        f"min {min(values):.2f}  q1 {q1:.2f}  median {q2:.2f}  q3 {q3:.2f}  max {max(values):.2f}"
    )


def _print(title: str, groups: Groups, similar: tuple[str, ...]) -> None:
    print(f"  {title} (reported at the threshold / pairs):")
    for name, scored in groups.items():
        kind = "similar" if name in similar else "dissimilar"
        reported = sum(r for _, _, r in scored)
        print(
            f"    {name:<18} {kind:<10} {reported:>4}/{len(scored):<4} {_quartiles([s for _, s, _ in scored])}"
        )
        extreme = (
            min(scored, key=lambda x: x[1]) if name in similar else max(scored, key=lambda x: x[1])
        )
        print(f"      {'lowest' if name in similar else 'highest'}: {extreme[0]} {extreme[1]:.2f}")


def report(k: int, window: int, threshold: float) -> None:
    started = time.perf_counter()
    files, functions = measure(k, window, threshold)
    print(f"K={k} WINDOW={window} threshold {threshold:g} ({time.perf_counter() - started:.1f} s)")
    _print("files", files, ("renamed copies", "wrong answers"))
    _print("functions", functions, ("edited copies",))
    low = min(s for g in ("edited copies",) for _, s, _ in functions[g])
    high = max(s for g in ("rewrites", "unrelated") for _, s, _ in functions[g])
    print(
        f"  margins: {low - threshold:+.2f} to the lowest edited copy, {threshold - high:+.2f} to the highest rewrite or unrelated function"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--k", type=int, nargs="+", default=[similarity.K])
    parser.add_argument("--window", type=int, nargs="+", default=[similarity.WINDOW])
    parser.add_argument("--threshold", type=float, default=similarity.THRESHOLD)
    args = parser.parse_args()
    for k, window in itertools.product(args.k, args.window):
        report(k, window, args.threshold)


if __name__ == "__main__":
    main()
