"""Sampling-based motion planning: grid search, PRM, RRT, RRT-Connect, RRT* and shortcutting.

Every planner works on a :class:`labkit.planning.PlanningProblem`, the same
for a 2-D world and for the 7-joint Franka:

- ``problem.sample(rng)`` draws a configuration uniformly from the bounds;
- ``problem.is_valid(q)`` / ``problem.is_valid_batch(qs)`` test configurations;
- ``problem.edge_valid(q_a, q_b)`` tests the straight segment between two
  configurations at ``problem.resolution``;
- ``problem.distance(a, b)`` is the Euclidean distance (it broadcasts);
- ``problem.start`` and ``problem.goal`` are the query.

A planner returns a :class:`labkit.planning.Path` (waypoints (N, dof) from
``problem.start`` to ``problem.goal``, every segment valid, plus a ``stats``
dict) or ``None`` when it gives up. Stochastic planners draw every random
number from the ``rng`` they are given, so a seed fixes the result.

The :class:`Tree` below stores a search tree for RRT, RRT-Connect and RRT*;
use it, it is not graded.
"""

from __future__ import annotations

import heapq
import math
import time

import numpy as np
from scipy.sparse import coo_array
from scipy.sparse.csgraph import dijkstra
from scipy.spatial import cKDTree

from labkit.planning import Path, PlanningProblem
from labkit.world2d import OccupancyGrid

__all__ = [
    "Tree",
    "grid_search",
    "prm_roadmap",
    "prm",
    "steer",
    "rrt",
    "rrt_connect",
    "rrt_star",
    "shortcut",
]


class Tree:
    """A tree of configurations with parent links and costs from the root.

    ``nodes[i]`` is a configuration, ``parents[i]`` the index of its parent
    (``-1`` for the root) and ``costs[i]`` the length of the tree path from
    the root to it. Nearest-neighbour queries are brute force over the
    stored nodes, which for the few thousand nodes of a planning query is
    faster than rebuilding a KD-tree after every insertion.
    """

    def __init__(self, root: np.ndarray, capacity: int = 1024):
        root = np.asarray(root, dtype=float)
        self._nodes = np.empty((capacity, root.size))
        self._nodes[0] = root
        self._parents = np.full(capacity, -1, dtype=int)
        self._costs = np.zeros(capacity)
        self.size = 1

    @property
    def nodes(self) -> np.ndarray:
        return self._nodes[: self.size]

    @property
    def parents(self) -> np.ndarray:
        return self._parents[: self.size]

    @property
    def costs(self) -> np.ndarray:
        return self._costs[: self.size]

    def add(self, q: np.ndarray, parent: int, cost: float | None = None) -> int:
        """Append ``q`` as a child of ``parent``; return its index.

        ``cost`` defaults to ``costs[parent] + ‖q - nodes[parent]‖``.
        """
        if self.size == len(self._nodes):
            grow = len(self._nodes)
            self._nodes = np.concatenate([self._nodes, np.empty_like(self._nodes[:grow])])
            self._parents = np.concatenate([self._parents, np.full(grow, -1, dtype=int)])
            self._costs = np.concatenate([self._costs, np.zeros(grow)])
        if cost is None:
            cost = self._costs[parent] + float(np.linalg.norm(q - self._nodes[parent]))
        index = self.size
        self._nodes[index], self._parents[index], self._costs[index] = q, parent, cost
        self.size += 1
        return index

    def nearest(self, q: np.ndarray) -> int:
        """Index of the node closest to ``q`` (Euclidean)."""
        gaps = self.nodes - q
        return int(np.einsum("ij,ij->i", gaps, gaps).argmin())

    def near(self, q: np.ndarray, radius: float) -> np.ndarray:
        """Indices of the nodes within ``radius`` of ``q``."""
        return np.flatnonzero(np.sum((self.nodes - q) ** 2, axis=1) <= radius * radius)

    def path_to(self, index: int) -> np.ndarray:
        """Configurations (M, dof) from the root to node ``index``."""
        chain = []
        while index >= 0:
            chain.append(index)
            index = int(self._parents[index])
        return self._nodes[chain[::-1]].copy()


def _stats(problem: PlanningProblem, started: float, **more) -> dict:
    return {"checks": problem.checks, "time": time.perf_counter() - started, **more}


# ------------------------------------------------------------ grid search
def grid_search(grid: OccupancyGrid, start, goal) -> Path | None:
    """Shortest 8-connected path over the free cells of ``grid`` (A*), or None.

    Moving to one of the 8 neighbouring cells costs the distance between the
    cell centres (``h`` or ``h√2`` for cells of side ``h``), so the path is
    the shortest one through cell centres. The heuristic is the straight
    distance between centres, which never overestimates, so A* returns an
    optimal path. ``start`` and ``goal`` are points; their cells must be free.

    Returns a Path with waypoints ``start, c_1, …, c_k, goal`` (the ``c_i``
    are cell centres, ``c_1`` the start cell, ``c_k`` the goal cell) and
    stats ``{"cost": length through the centres, "expanded": number of cells
    expanded, "closed": (nx, ny) bool array of the expanded cells}``.

    Graded: the path is valid, steps between neighbouring free cell centres and
    costs no more than the grader's own 8-connected shortest path; a walled-in
    goal gives None.
    """
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    # BEGIN SOLUTION hint: A* with a heap of (f = g + h, cell); neighbours are the 8 surrounding free cells
    started = time.perf_counter()
    s, g = (tuple(int(v) for v in grid.cell_of(p)) for p in (start, goal))
    free = grid.free
    if not (free[s] and free[g]):
        raise ValueError(f"the start cell {s} and the goal cell {g} must be free")
    h = grid.resolution
    moves = [(di, dj) for di in (-1, 0, 1) for dj in (-1, 0, 1) if di or dj]

    def heuristic(cell: tuple[int, int]) -> float:
        return h * math.hypot(cell[0] - g[0], cell[1] - g[1])

    cost = {s: 0.0}
    parent: dict[tuple[int, int], tuple[int, int] | None] = {s: None}
    closed = np.zeros(grid.shape, dtype=bool)
    frontier = [(heuristic(s), s)]
    while frontier:
        _, cell = heapq.heappop(frontier)
        if closed[cell]:
            continue
        closed[cell] = True
        if cell == g:
            break
        for di, dj in moves:
            nxt = (cell[0] + di, cell[1] + dj)
            if not (0 <= nxt[0] < grid.shape[0] and 0 <= nxt[1] < grid.shape[1]):
                continue
            if not free[nxt] or closed[nxt]:
                continue
            new_cost = cost[cell] + h * math.hypot(di, dj)
            if new_cost < cost.get(nxt, math.inf):
                cost[nxt], parent[nxt] = new_cost, cell
                heapq.heappush(frontier, (new_cost + heuristic(nxt), nxt))
    if not closed[g]:
        return None
    cells, cell = [], g
    while cell is not None:
        cells.append(cell)
        cell = parent[cell]
    centres = grid.cell_center(np.array(cells[::-1]))
    waypoints = np.vstack([start, centres, goal])
    stats = {
        "cost": cost[g],
        "expanded": int(closed.sum()),
        "closed": closed,
        "time": time.perf_counter() - started,
    }
    return Path(waypoints, stats)
    # END SOLUTION


# -------------------------------------------------------------------- PRM
def prm_roadmap(
    problem: PlanningProblem, rng: np.random.Generator, n_samples: int = 300, k: int = 10
) -> tuple[np.ndarray, np.ndarray]:
    """A probabilistic roadmap: ``(nodes, edges)``.

    Draw ``n_samples`` configurations, keep the valid ones as ``nodes``
    (M, dof), connect each node to its ``k`` nearest neighbours (a KD-tree,
    ``scipy.spatial.cKDTree``) and keep the valid connections as ``edges``,
    an (E, 2) int array of node indices with ``i < j``, each pair once.

    Graded: the nodes are valid, every edge joins k-nearest neighbours and is
    collision-free (re-checked on the exact obstacles), and at least 90 % of the
    valid k-nearest connections are kept.
    """
    # BEGIN SOLUTION hint: sample, filter with problem.is_valid_batch, query cKDTree(nodes) for k + 1 neighbours
    samples = np.array([problem.sample(rng) for _ in range(n_samples)]).reshape(-1, problem.dof)
    nodes = samples[problem.is_valid_batch(samples)] if n_samples else samples
    if len(nodes) < 2:
        return nodes, np.zeros((0, 2), dtype=int)
    _, neighbours = cKDTree(nodes).query(nodes, k=min(k + 1, len(nodes)))
    pairs = {
        (min(i, int(j)), max(i, int(j)))
        for i, row in enumerate(neighbours)
        for j in row[1:]
        if int(j) != i
    }
    edges = [pair for pair in sorted(pairs) if problem.edge_valid(nodes[pair[0]], nodes[pair[1]])]
    return nodes, np.array(edges, dtype=int).reshape(-1, 2)
    # END SOLUTION


def prm(
    problem: PlanningProblem, rng: np.random.Generator, n_samples: int = 300, k: int = 10
) -> Path | None:
    """Plan with a PRM: build a roadmap, connect start and goal, search it; None if unconnected.

    Start and goal are each connected to their ``k`` nearest roadmap nodes
    (valid edges only); the shortest path in the graph (edge weight = length,
    Dijkstra, e.g. ``scipy.sparse.csgraph.dijkstra``) is returned with stats
    ``{"nodes": roadmap nodes, "edges": roadmap edges, "checks", "time"}``.

    Graded: every path is valid and paths are found for most seeds in the forest
    and the maze (``prm_roadmap`` is checked first).
    """
    # BEGIN SOLUTION hint: append start and goal to the nodes, add their edges, run dijkstra on the graph
    started = time.perf_counter()
    nodes, edges = prm_roadmap(problem, rng, n_samples, k)
    everything = np.vstack([nodes, problem.start, problem.goal]).reshape(-1, problem.dof)
    s, g = len(nodes), len(nodes) + 1
    links = [tuple(e) for e in edges]
    if problem.edge_valid(problem.start, problem.goal):
        links.append((s, g))
    if len(nodes):
        tree = cKDTree(nodes)
        for index in (s, g):
            _, neighbours = tree.query(everything[index], k=min(k, len(nodes)))
            for j in np.atleast_1d(neighbours):
                if problem.edge_valid(everything[index], nodes[j]):
                    links.append((int(j), index))
    stats = {"nodes": nodes, "edges": edges}
    if not links:
        return None
    links = np.array(links, dtype=int)
    weights = np.linalg.norm(everything[links[:, 0]] - everything[links[:, 1]], axis=1)
    graph = coo_array((weights + 1e-12, (links[:, 0], links[:, 1])), shape=(g + 1, g + 1))
    distances, predecessors = dijkstra(graph, directed=False, indices=s, return_predecessors=True)
    if not np.isfinite(distances[g]):
        return None
    chain, node = [], g
    while node >= 0:
        chain.append(node)
        node = int(predecessors[node])
    return Path(everything[chain[::-1]], _stats(problem, started, **stats))
    # END SOLUTION


# -------------------------------------------------------------------- RRT
def steer(q_from, q_to, step_size: float) -> np.ndarray:
    """The configuration at most ``step_size`` from ``q_from`` on the way to ``q_to``.

    ``q_to`` itself when ``‖q_to - q_from‖ <= step_size``, else
    ``q_from + step_size (q_to - q_from) / ‖q_to - q_from‖``.

    Graded: the point for targets farther and nearer than ``step_size``, in 2-D
    and 3-D; every tree planner's test checks ``steer`` first. Return a new
    array: in a planner ``q_from`` is a node of the tree.
    """
    # BEGIN SOLUTION hint: return a new array: q_from may be a row of the tree, and np.asarray does not copy
    q_from, q_to = np.asarray(q_from, dtype=float), np.asarray(q_to, dtype=float)
    delta = q_to - q_from
    gap = math.sqrt(float(delta @ delta))
    if gap <= step_size:
        return q_to.copy()
    return q_from + (step_size / gap) * delta
    # END SOLUTION


def rrt(
    problem: PlanningProblem,
    rng: np.random.Generator,
    step_size: float = 0.5,
    goal_bias: float = 0.05,
    max_iterations: int = 5000,
) -> Path | None:
    """The classic RRT; None if the goal is not reached within ``max_iterations``.

    Each iteration: sample ``q_rand`` (the goal with probability
    ``goal_bias``, else ``problem.sample(rng)``); find the nearest tree node;
    ``q_new = steer(q_near, q_rand, step_size)``; if the edge
    ``q_near → q_new`` is valid, add ``q_new``; if ``q_new`` is within
    ``step_size`` of the goal and the edge to the goal is valid, add the goal
    and return the tree path. Stats: ``{"nodes", "parents", "iterations",
    "checks", "time"}`` (the tree, for plotting).

    Graded: valid paths for most seeds in the maze and the forest, no segment
    longer than ``step_size``; the same seed gives the same path, another seed
    another one.
    """
    # BEGIN SOLUTION hint: draw rng.random() for the goal bias first in every iteration
    started = time.perf_counter()
    tree = Tree(problem.start)
    goal = problem.goal
    for iteration in range(1, max_iterations + 1):
        q_rand = goal if rng.random() < goal_bias else problem.sample(rng)
        near = tree.nearest(q_rand)
        q_new = steer(tree.nodes[near], q_rand, step_size)
        if not problem.edge_valid(tree.nodes[near], q_new):
            continue
        new = tree.add(q_new, near)
        if problem.distance(q_new, goal) <= step_size and problem.edge_valid(q_new, goal):
            end = new if np.array_equal(q_new, goal) else tree.add(goal.copy(), new)
            stats = _stats(
                problem, started, nodes=tree.nodes, parents=tree.parents, iterations=iteration
            )
            return Path(tree.path_to(end), stats)
    return None
    # END SOLUTION


def rrt_connect(
    problem: PlanningProblem,
    rng: np.random.Generator,
    step_size: float = 0.5,
    max_iterations: int = 5000,
) -> Path | None:
    """RRT-Connect (Kuffner & LaValle 2000): two trees that grow towards each other.

    Trees grow from the start and from the goal. Each iteration extends one
    tree by one step towards a random sample; if that succeeds, the other
    tree *connects*: it steps towards the new node repeatedly (nodes every
    ``step_size``, each edge checked) until it reaches it (solved) or an edge is
    invalid. Then the trees swap roles. Stats: ``{"nodes", "parents", "iterations",
    "checks", "time"}`` of the start tree.

    Graded: valid paths for most seeds through the narrow gap, and for every
    seed in the three Franka scenes.
    """

    # BEGIN SOLUTION hint: connect is extend repeated: steer, check the edge, add, until the target is reached or an edge is invalid
    def connect(tree: Tree, target: np.ndarray) -> int | None:
        """Grow ``tree`` straight towards ``target``; the index of the node at ``target``, or None.

        From the nearest node, steps of ``step_size`` towards ``target``, each edge
        checked with ``problem.edge_valid`` (for the arm, certified free along its
        whole length) and kept as a node, until ``target`` is reached (solved) or an
        edge is invalid (the nodes before it stay in the tree).
        """
        parent = tree.nearest(target)
        while True:
            q = tree.nodes[parent]
            q_new = steer(q, target, step_size)
            if not problem.edge_valid(q, q_new):
                return None
            parent = tree.add(q_new, parent)
            if np.array_equal(q_new, target):
                return parent

    started = time.perf_counter()
    trees = [Tree(problem.start), Tree(problem.goal)]
    for iteration in range(1, max_iterations + 1):
        growing, other = trees if iteration % 2 else trees[::-1]
        q_rand = problem.sample(rng)
        near = growing.nearest(q_rand)
        q_new = steer(growing.nodes[near], q_rand, step_size)
        if not problem.edge_valid(growing.nodes[near], q_new):
            continue
        new = growing.add(q_new, near)
        reached = connect(other, q_new)
        if reached is None:
            continue
        a, b = (new, reached) if growing is trees[0] else (reached, new)
        waypoints = np.vstack([trees[0].path_to(a), trees[1].path_to(b)[::-1][1:]])
        stats = _stats(
            problem, started, nodes=trees[0].nodes, parents=trees[0].parents, iterations=iteration
        )
        return Path(waypoints, stats)
    return None
    # END SOLUTION


def rrt_star(
    problem: PlanningProblem,
    rng: np.random.Generator,
    step_size: float = 0.5,
    goal_bias: float = 0.05,
    max_iterations: int = 2000,
    radius: float | None = None,
) -> Path | None:
    """RRT* (Karaman & Frazzoli 2011): RRT that chooses parents and rewires; None if unsolved.

    Like :func:`rrt`, but ``q_new`` takes as parent the node within the
    rewiring radius that gives it the lowest cost (cost = path length from
    the start) through a valid edge, and then every near node that would be
    cheaper through ``q_new`` is rewired to it (costs of its descendants
    drop by the same amount). The radius is ``radius`` or, if None,
    ``min(step_size, γ (log n / n)^{1/d})`` with ``n`` the tree size, ``d``
    the dimension and ``γ = 2 (1 + 1/d)^{1/d} (volume of C / volume of the
    unit ball)^{1/d}``.

    It runs all ``max_iterations`` and returns the cheapest path to the goal
    found (nodes within ``step_size`` of the goal with a valid edge to it), so
    more iterations never give a longer path. Draw the random numbers
    iteration by iteration, as in :func:`rrt` (not all at the start): then a
    run of ``n`` iterations repeats the first ``n`` of a longer run with the
    same seed, which is how this property is checked. Stats: ``{"nodes", "parents",
    "cost", "iterations", "checks", "time"}``.

    Graded: the same seed gives the same path; the length after 250, 500 and
    1000 iterations never increases; after 1200 iterations the paths among the
    polygons average within 1.09 times the grid optimum (RRT without rewiring
    averages 1.2 times).
    """
    # BEGIN SOLUTION hint: keep children lists so a rewire can lower the costs of a whole subtree
    started = time.perf_counter()
    d = problem.dof
    volume = float(np.prod(problem.upper - problem.lower))
    unit_ball = math.pi ** (d / 2) / math.gamma(d / 2 + 1)
    gamma = 2 * (1 + 1 / d) ** (1 / d) * (volume / unit_ball) ** (1 / d)
    tree = Tree(problem.start)
    children: list[list[int]] = [[]]
    goal = problem.goal
    to_goal: dict[int, float] = {}  # node → length of its valid edge to the goal
    for _ in range(max_iterations):
        q_rand = goal if rng.random() < goal_bias else problem.sample(rng)
        nearest = tree.nearest(q_rand)
        q_new = steer(tree.nodes[nearest], q_rand, step_size)
        if not problem.edge_valid(tree.nodes[nearest], q_new):
            continue
        n = tree.size + 1
        r = radius if radius is not None else min(step_size, gamma * (math.log(n) / n) ** (1 / d))
        near = tree.near(q_new, max(r, 1e-12))
        lengths = problem.distance(tree.nodes[near], q_new)
        best, best_cost = (
            nearest,
            tree.costs[nearest] + problem.distance(tree.nodes[nearest], q_new),
        )
        for j in np.argsort(tree.costs[near] + lengths):
            i = int(near[j])
            if tree.costs[i] + lengths[j] >= best_cost:
                break
            if problem.edge_valid(tree.nodes[i], q_new):
                best, best_cost = i, tree.costs[i] + lengths[j]
                break
        new = tree.add(q_new, best, best_cost)
        children[best].append(new)
        children.append([])
        for j, i in enumerate(near):
            i = int(i)
            if i == best or tree.costs[new] + lengths[j] >= tree.costs[i] - 1e-12:
                continue
            if not problem.edge_valid(q_new, tree.nodes[i]):
                continue
            children[tree.parents[i]].remove(i)
            children[new].append(i)
            tree._parents[i] = new
            drop = tree.costs[i] - (tree.costs[new] + lengths[j])
            stack = [i]
            while stack:
                k = stack.pop()
                tree._costs[k] -= drop
                stack += children[k]
        gap = problem.distance(q_new, goal)
        if gap <= step_size and problem.edge_valid(q_new, goal):
            to_goal[new] = gap
    if not to_goal:
        return None
    end = min(to_goal, key=lambda i: tree.costs[i] + to_goal[i])
    waypoints = tree.path_to(end)
    if not np.array_equal(waypoints[-1], goal):
        waypoints = np.vstack([waypoints, goal])
    stats = _stats(
        problem,
        started,
        nodes=tree.nodes,
        parents=tree.parents,
        cost=float(tree.costs[end] + to_goal[end]),
        iterations=max_iterations,
    )
    return Path(waypoints, stats)
    # END SOLUTION


# -------------------------------------------------------------- shortcut
def shortcut(
    problem: PlanningProblem, path: Path, rng: np.random.Generator, iterations: int = 100
) -> Path:
    """Random shortcutting: a path that is never longer and still valid.

    ``iterations`` times: pick two distinct points on the path uniformly by
    arc length, on segments ``i < j``; if the straight edge between them is
    valid, replace the part of the path between them by that edge. By the
    triangle inequality the length never grows. Stats: ``{"length_before",
    "length_after", "checks", "time"}``.

    Graded: the result is valid and never longer, and jagged staircase paths
    get at least 10 % shorter.
    """
    # BEGIN SOLUTION hint: parametrise the path by arc length with np.cumsum of the segment lengths
    started = time.perf_counter()
    waypoints = np.array(path.waypoints if isinstance(path, Path) else path, dtype=float)
    before = Path(waypoints).length()
    for _ in range(iterations):
        lengths = np.linalg.norm(np.diff(waypoints, axis=0), axis=1)
        total = lengths.sum()
        if len(waypoints) < 3 or total <= 0:
            break
        arc = np.concatenate([[0.0], np.cumsum(lengths)])
        a, b = np.sort(rng.uniform(0.0, total, size=2))
        i = min(int(np.searchsorted(arc, a, side="right")) - 1, len(lengths) - 1)
        j = min(int(np.searchsorted(arc, b, side="right")) - 1, len(lengths) - 1)
        if i == j:
            continue
        q_a = waypoints[i] + (a - arc[i]) / max(lengths[i], 1e-300) * (
            waypoints[i + 1] - waypoints[i]
        )
        q_b = waypoints[j] + (b - arc[j]) / max(lengths[j], 1e-300) * (
            waypoints[j + 1] - waypoints[j]
        )
        if problem.edge_valid(q_a, q_b):
            waypoints = np.vstack([waypoints[: i + 1], q_a, q_b, waypoints[j + 1 :]])
    after = Path(waypoints).length()
    return Path(waypoints, _stats(problem, started, length_before=before, length_after=after))
    # END SOLUTION
