"""The arrays the compiled passes of :mod:`labkit.geometry.compiled` read, as one numba
``StructRef``.

numba types a tuple of arrays field by field at every call (37 arrays: about 8 µs); a
``StructRef`` is one object of one type (about 2 µs a call), and its fields are the same
arrays, read in place. :meth:`SphereArrays.make` coerces every array to a fixed dtype and
layout, so that every model, in every scene, has the same numba type and the passes are
compiled once. :func:`tiny_arrays` is a one-sphere model on which :func:`warm_up
<labkit.geometry.compiled.warm_up>` runs each pass.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.core import types
from numba.experimental import structref

__all__ = ["FIELDS", "SphereArrays", "tiny_arrays"]

#: the arrays of a :class:`SphereArrays`, in order
FIELDS = (
    "offsets",
    "post",
    "has_post",
    "parent",
    "joint",
    "ref",
    "lower",
    "upper",
    "sphere_body",
    "sphere_centre",
    "sphere_radius",
    "env_spheres",
    "grid_scale",
    "grid_shift",
    "grid_shape",
    "grid_strides",
    "grid_first",
    "grid_second",
    "grid_nearest",
    "obs_pos",
    "obs_rot_t",
    "obs_half",
    "obs_round",
    "allowed_inf",
    "group_centre",
    "group_body",
    "group_segment",
    "group_segment_radius",
    "gp_groups",
    "gp_threshold",
    "gp_start",
    "gp_count",
    "gp_apart",
    "pairs",
    "pair_radius",
    "reach",
    "gp_reach",
)


@structref.register
class _SphereArraysType(types.StructRef):
    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(kind)) for name, kind in fields)


class SphereArrays(structref.StructRefProxy):
    """The arrays of one sphere model that the compiled passes read (C-contiguous, fixed dtypes:
    :meth:`make` coerces them, so that every model shares one compiled version).

    Chain (B bodies, parents first): ``offsets`` (B, 3, 4) the pose ``[R | p]`` of each body
    in its parent at zero joint angle (the root's in the world), ``post`` (B, 3, 4) a pose
    applied after the hinge where ``has_post``, ``parent`` (B,), ``joint`` (B,) the hinge
    coordinate (-1: none), ``ref`` (7,) the joint angle of zero rotation, ``lower``,
    ``upper`` (7,) the joint limits. Spheres (S): ``sphere_body``, ``sphere_centre`` (in the
    body), ``sphere_radius``, ``env_spheres`` (those that may meet an obstacle). Grid:
    ``grid_scale``, ``grid_shift`` (3,), ``grid_shape``, ``grid_strides`` (3,),
    ``grid_first``, ``grid_second`` (lower bounds), ``grid_nearest``. Obstacles (O, rounded
    boxes): ``obs_pos``, ``obs_rot_t`` (Rᵀ), ``obs_half``, ``obs_round``, ``allowed_inf``
    (S, O: 0 where the sphere may meet the obstacle, else inf). Self pairs: the geoms'
    bounding spheres ``group_centre``, ``group_body``, and segments with a radius that
    contain their spheres ``group_segment`` (G, 2, 3), ``group_segment_radius``; per geom pair ``gp_groups`` (GP, 2),
    ``gp_threshold`` (the two radii added), its sphere pairs ``gp_start``, ``gp_count``,
    ``gp_apart`` (proven apart within the joint limits); per sphere pair ``pairs`` (P, 2),
    ``pair_radius``. Motion bounds: ``reach`` (S, 7) per sphere, ``gp_reach`` (GP, 7) per
    geom pair (the largest of its sphere pairs', joint by joint).
    """

    @classmethod
    def make(cls, **arrays) -> SphereArrays:
        """The arrays coerced to their dtypes and shapes (see the class): writeable C-ordered
        copies, so that every model has the same numba type (one compiled version, and a
        call costs one type check, not one per array)."""
        out = {}
        for name in FIELDS:
            if name != "grid_scale":
                out[name] = np.array(arrays[name], dtype=_DTYPES.get(name, np.float64), order="C")
        for name, columns in _COLUMNS.items():
            out[name] = out[name].reshape(-1, *columns)
        out["grid_scale"] = float(arrays["grid_scale"])
        return _construct(*(out[name] for name in FIELDS))


structref.define_proxy(SphereArrays, _SphereArraysType, list(FIELDS))


@numba.njit(cache=True)
def _construct(*arrays):
    """``SphereArrays(*arrays)``, compiled once and cached on disk: the proxy's own
    ``__new__`` compiles its constructor again in every process (about 1 s)."""
    return SphereArrays(*arrays)


_INTS = (
    "parent",
    "joint",
    "sphere_body",
    "env_spheres",
    "grid_shape",
    "grid_strides",
    "group_body",
    "gp_groups",
    "gp_start",
    "gp_count",
    "pairs",
)
_DTYPES = {name: np.int64 for name in _INTS}
_DTYPES.update(
    has_post=np.bool_,
    gp_apart=np.bool_,
    grid_first=np.float32,
    grid_second=np.float32,
    grid_nearest=np.int32,
)
#: trailing shapes of the 2-D and 3-D arrays (so that empty ones keep their rank)
_COLUMNS = {
    "offsets": (3, 4),
    "post": (3, 4),
    "sphere_centre": (3,),
    "obs_pos": (3,),
    "obs_rot_t": (3, 3),
    "obs_half": (3,),
    "group_centre": (3,),
    "group_segment": (2, 3),
    "gp_groups": (2,),
    "pairs": (2,),
    "reach": (7,),
    "gp_reach": (7,),
}


def tiny_arrays() -> SphereArrays:
    """A one-body, one-sphere, one-obstacle model: every pass runs on it in microseconds."""
    offsets = np.zeros((1, 3, 4))
    offsets[0, :, :3] = np.eye(3)
    return SphereArrays.make(
        offsets=offsets,
        post=offsets.copy(),
        has_post=[False],
        parent=[-1],
        joint=[0],
        ref=np.zeros(7),
        lower=-np.ones(7),
        upper=np.ones(7),
        sphere_body=[0],
        sphere_centre=[[0.5, 0.0, 0.0]],
        sphere_radius=[0.1],
        env_spheres=[0],
        grid_scale=1.0,
        grid_shift=np.full(3, 1.5),
        grid_shape=[3, 3, 3],
        grid_strides=[9, 3, 1],
        grid_first=np.zeros(27),
        grid_second=np.zeros(27),
        grid_nearest=np.zeros(27),
        obs_pos=[[0.0, 0.0, 2.0]],
        obs_rot_t=np.eye(3)[None],
        obs_half=[[0.1, 0.1, 0.1]],
        obs_round=[0.0],
        allowed_inf=[[0.0]],
        group_centre=np.zeros((0, 3)),
        group_body=np.zeros(0),
        group_segment=np.zeros((0, 2, 3)),
        group_segment_radius=np.zeros(0),
        gp_groups=np.zeros((0, 2)),
        gp_threshold=np.zeros(0),
        gp_start=np.zeros(0),
        gp_count=np.zeros(0),
        gp_apart=np.zeros(0),
        pairs=np.zeros((0, 2)),
        pair_radius=np.zeros(0),
        reach=np.full((1, 7), 0.5),
        gp_reach=np.zeros((0, 7)),
    )
