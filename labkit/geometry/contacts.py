"""Which geom pairs MuJoCo's collision detection considers, read from a compiled model.

``mj_collision`` tests a geom pair only when

1. the types are compatible: ``(contype₁ & conaffinity₂) or (contype₂ & conaffinity₁)``;
2. the bodies are not filtered (``filterBodyPair`` in ``engine_collision_driver.c``):
   not the same weld body; not both without degrees of freedom (static geoms never
   touch each other, nor the ``link0`` base a mocap obstacle); and, unless the
   ``filterparent`` flag is disabled, not a weld body and the weld body of its
   parent when neither is the world;
3. the body pair is not excluded by a ``<contact><exclude>``;

or when the pair is listed explicitly in ``<contact><pair>`` (which skips all
three tests). A sphere model that wants MuJoCo's notion of "in collision" must
check exactly these pairs: checking more rejects configurations MuJoCo allows
(the arm's own capsules overlap at every joint), checking fewer misses
collisions.
"""

from __future__ import annotations

import mujoco

__all__ = ["collides_with", "body_pair_filtered"]


def body_pair_filtered(model: mujoco.MjModel, body1: int, body2: int) -> bool:
    """Whether MuJoCo discards every geom pair of these two bodies (rules 2 and 3 above)."""
    weld1, weld2 = int(model.body_weldid[body1]), int(model.body_weldid[body2])
    if weld1 == weld2:
        return True
    if model.body_dofnum[weld1] == 0 and model.body_dofnum[weld2] == 0:
        return True
    filterparent = not model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_FILTERPARENT
    if filterparent and weld1 != 0 and weld2 != 0:
        parent1 = int(model.body_weldid[model.body_parentid[weld1]])
        parent2 = int(model.body_weldid[model.body_parentid[weld2]])
        if weld1 == parent2 or weld2 == parent1:
            return True
    low, high = sorted((int(body1), int(body2)))
    signature = (low << 16) + high
    return bool(model.nexclude) and signature in set(model.exclude_signature.tolist())


def collides_with(model: mujoco.MjModel, geom1: int, geom2: int) -> bool:
    """Whether ``mj_collision`` tests geoms ``geom1`` and ``geom2`` (see the module docstring)."""
    for p in range(model.npair):
        if {int(model.pair_geom1[p]), int(model.pair_geom2[p])} == {int(geom1), int(geom2)}:
            return True
    if geom1 == geom2:
        return False
    compatible = (model.geom_contype[geom1] & model.geom_conaffinity[geom2]) or (
        model.geom_contype[geom2] & model.geom_conaffinity[geom1]
    )
    if not compatible:
        return False
    return not body_pair_filtered(model, model.geom_bodyid[geom1], model.geom_bodyid[geom2])
