"""Random joint configurations within a model's ranges, for tests, benchmarks and
sampling-based tools (reachability maps, restarts of batch IK).

>>> rng = np.random.default_rng(0)
>>> q = qpik.sampling.random_configuration(model, rng)  # (nq,)
"""

from __future__ import annotations

import mujoco
import numpy as np

from .exceptions import InvalidValueError

FREE_POSITION_HALF_WIDTH = 1.0
"""Half-width (m) of the box, centred on the model's reference position ``qpos0``, in
which free joints' positions and unlimited slides are drawn."""

_FREE, _BALL = int(mujoco.mjtJoint.mjJNT_FREE), int(mujoco.mjtJoint.mjJNT_BALL)


def random_configuration(
    model: mujoco.MjModel,
    rng: np.random.Generator | int,
    shrink: float = 1.0,
    half_width: float = FREE_POSITION_HALF_WIDTH,
) -> np.ndarray:
    r"""A random configuration ``q`` of shape ``(nq,)``, drawn from ``rng``.

    Per joint:

    - limited hinge/slide with range :math:`[l, u]`: uniform in
      :math:`m \pm s\,(u - l)/2` with :math:`m = (l + u)/2` and ``s = shrink`` (rad, m);
    - unlimited hinge: uniform in :math:`[-\pi, \pi]` (all angles); unlimited slide:
      uniform in :math:`q_0 \pm` ``half_width`` (m);
    - ball: a uniform unit quaternion (w, x, y, z) — normalised 4-D Gaussian, uniform on
      :math:`S^3` and so on SO(3); a limited ball (rotation angle ≤ r) gets a uniform
      axis and an angle uniform in :math:`[0, s\,r]`;
    - free: position uniform in the box :math:`p_0 \pm` ``half_width`` (m) around the
      body's reference position, orientation a uniform unit quaternion.

    All the hinges and slides are drawn first, in one call ``rng.uniform(-1, 1, n)``,
    then the ball and free joints in joint order, so a seed gives the same ``q`` on
    every machine.

    Args:
        model: MuJoCo model.
        rng: A ``numpy.random.Generator``, or an integer seed for one.
        shrink: Fraction ``s`` in (0, 1] of each limited range to use (1 = all of it;
            0.9 keeps 5 % away from each bound).
        half_width: Half-width of the position box of free joints and unlimited slides
            (m), > 0.
    """
    return ConfigurationSampler(model, half_width).draw(rng, shrink)


class ConfigurationSampler:
    """:func:`random_configuration` with the model's sampling intervals worked out once,
    for loops that draw many (IK's restarts): ``draw(rng, shrink)`` gives the same ``q``
    as ``random_configuration(model, rng, shrink, half_width)``; ``place(U, shrink)``
    puts the hinges and slides where given uniform numbers say (batch IK's restarts,
    from :func:`keyed_uniform`).

    Args:
        model: MuJoCo model.
        half_width: As in :func:`random_configuration` (m), > 0.
    """

    def __init__(self, model: mujoco.MjModel, half_width: float = FREE_POSITION_HALF_WIDTH):
        if not 0.0 < half_width < np.inf:
            raise InvalidValueError(f"half_width must be finite and > 0 m, got {half_width!r}")
        self._model, self._half_width = model, half_width
        types = model.jnt_type.astype(int)
        scalar = [j for j in range(model.njnt) if types[j] not in (_FREE, _BALL)]
        self._adr = model.jnt_qposadr[scalar]
        self._limited = model.jnt_limited[scalar].astype(bool)
        self._mid, self._half = _scalar_mid_half(model, scalar, half_width, 1.0)
        self._others = [j for j in range(model.njnt) if types[j] in (_FREE, _BALL)]
        # An arm: every qpos entry a limited hinge or slide, in order (no copy, no mask).
        self._dense = (
            not self._others and bool(self._limited.all())
            and np.array_equal(self._adr, np.arange(model.nq))
        )  # fmt: skip

    def intervals(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(qpos entries, centres, half-widths, limited)`` of the hinges and slides, in
        joint order: :meth:`draw` and :meth:`place` put entry ``k`` at ``centre + h·u``,
        ``u`` uniform in [−1, 1), ``h`` the half-width (times ``shrink`` where limited)."""
        out = []
        for a in (self._adr, self._mid, self._half, self._limited):
            view = a.view()
            view.setflags(write=False)  # the sampler's own: read, never written
            out.append(view)
        return out[0], out[1], out[2], out[3]

    def place(self, U: np.ndarray, shrink: np.ndarray) -> np.ndarray:
        """Configurations (M × ``nq``) from numbers ``U`` (M × the hinges and slides)
        uniform in [−1, 1): row ``i`` puts hinge or slide ``k`` at ``centre + h·U[i, k]``,
        ``h`` its half-width, times ``shrink[i]`` where limited; the ball and free joints
        stay at ``qpos0``."""
        half = np.where(self._limited, shrink[:, None] * self._half, self._half)
        Q = np.tile(self._model.qpos0, (len(U), 1))
        Q[:, self._adr] = self._mid + half * U
        return Q

    def draw(self, rng: np.random.Generator | int, shrink: float = 1.0) -> np.ndarray:
        """A random configuration (``nq``) from ``rng`` (see :func:`random_configuration`)."""
        if not 0.0 < shrink <= 1.0:
            raise InvalidValueError(f"shrink must be in (0, 1], got {shrink!r}")
        rng = _generator(rng)
        if self._dense:  # the same floats as below, without the copy and the masks
            half = self._half if shrink == 1.0 else shrink * self._half
            return self._mid + half * rng.uniform(-1, 1, len(self._adr))
        model = self._model
        q = model.qpos0.copy()
        half = self._half
        if shrink != 1.0:
            half = np.where(self._limited, shrink * half, half)
        q[self._adr] = self._mid + half * rng.uniform(-1, 1, len(self._adr))
        for j in self._others:
            a = model.jnt_qposadr[j]
            if int(model.jnt_type[j]) == _FREE:
                w = self._half_width
                q[a : a + 3] = model.qpos0[a : a + 3] + rng.uniform(-w, w, 3)
                q[a + 3 : a + 7] = random_quaternion(rng)
            else:
                max_angle = shrink * model.jnt_range[j, 1] if model.jnt_limited[j] else None
                q[a : a + 4] = random_quaternion(rng, max_angle)
        return q


STREAM_STEP = 0x9E3779B97F4A7C15
"""SplitMix64's increment (⌊2⁶⁴/φ⌋, odd), the step between a keyed stream's states."""
MIX_SHIFTS = (30, 27, 31)
"""The shifts of SplitMix64's output function ``z ^= z >> 30; z *= a; z ^= z >> 27;
z *= b; z ^= z >> 31`` (64-bit words, products modulo 2⁶⁴)."""
MIX_FACTORS = (0xBF58476D1CE4E5B9, 0x94D049BB133111EB)
"""The factors ``a``, ``b`` of SplitMix64's output function (:data:`MIX_SHIFTS`)."""
_U64 = 2**64 - 1


def mix64(z: np.ndarray) -> np.ndarray:
    """SplitMix64's output function (:data:`MIX_SHIFTS`) of each uint64 word of the
    array ``z``: a bijection of 64-bit words whose every output bit depends on every
    input bit (products modulo 2⁶⁴)."""
    (s1, s2, s3), (a, b) = MIX_SHIFTS, MIX_FACTORS
    z = np.asarray(z, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = (z ^ (z >> np.uint64(s1))) * np.uint64(a)
        z = (z ^ (z >> np.uint64(s2))) * np.uint64(b)
    return z ^ (z >> np.uint64(s3))


def stream_keys(seed: int, keys: np.ndarray) -> np.ndarray:
    """The first states (uint64) of the keyed streams of ``(seed, key)`` for each of the
    non-negative integers ``keys``: ``mix64(mix64(seed + s) + (key + 1)·s)``, ``s`` the
    :data:`STREAM_STEP` (``seed`` taken modulo 2⁶⁴)."""
    step = np.uint64(STREAM_STEP)
    with np.errstate(over="ignore"):
        start = mix64(np.array([int(seed) & _U64], dtype=np.uint64) + step)
        return mix64(start + (np.asarray(keys, dtype=np.uint64) + np.uint64(1)) * step)


def keyed_uniform(states: np.ndarray, first: np.ndarray, n: int) -> np.ndarray:
    """Numbers uniform in [−1, 1) (M × ``n``): row ``i`` the draws ``first[i]`` …
    ``first[i] + n − 1`` of the stream whose first state is ``states[i]``
    (:func:`stream_keys`), draw ``j`` being ``mix64(state + (j + 1)·s)``'s 53 high bits
    over 2⁵² minus 1 — SplitMix64, indexed.

    A stream is a function of its key and draw index only: the restarts of a batch
    member depend on the member alone, and compiled code draws the same numbers
    without a generator object (``qpik.compiled.draws``)."""
    step = np.uint64(STREAM_STEP)
    j = np.asarray(first, dtype=np.uint64)[:, None] + np.arange(1, n + 1, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = mix64(np.asarray(states, dtype=np.uint64)[:, None] + j * step)
    return (z >> np.uint64(11)).astype(np.float64) * 2.0**-52 - 1.0


def _scalar_mid_half(
    model: mujoco.MjModel, joints: list[int], half_width: float, shrink: float
) -> tuple[np.ndarray, np.ndarray]:
    """Centre and half-width of the sampling interval of each hinge/slide (rad, m)."""
    limited = model.jnt_limited[joints].astype(bool)
    hinge = model.jnt_type[joints] == int(mujoco.mjtJoint.mjJNT_HINGE)
    q0 = model.qpos0[model.jnt_qposadr[joints]]
    lo, hi = model.jnt_range[joints, 0], model.jnt_range[joints, 1]
    mid = np.where(limited, 0.5 * (lo + hi), np.where(hinge, 0.0, q0))
    half = np.where(limited, 0.5 * (hi - lo) * shrink, np.where(hinge, np.pi, half_width))
    return mid, half


def random_quaternion(rng: np.random.Generator | int, max_angle: float | None = None) -> np.ndarray:
    r"""A random unit quaternion (w, x, y, z).

    With ``max_angle=None``: uniform on :math:`S^3` (a normalised 4-D standard normal;
    the Haar measure of SO(3)). Otherwise rotation angle θ uniform in
    ``[0, max_angle]`` (rad) about a uniform axis u: :math:`(\cos\frac{θ}{2},
    \sin\frac{θ}{2}\,u)`, so every draw stays within a ball joint's limit cone.
    """
    rng = _generator(rng)
    if max_angle is None:
        while True:  # a zero draw has probability 0; loop rather than divide by it
            x = rng.standard_normal(4)
            n = np.linalg.norm(x)
            if n > 1e-12:
                return x / n
    axis = random_quaternion(rng)[1:]  # uniform direction (symmetry of S^3 in x, y, z)
    axis /= np.linalg.norm(axis)
    angle = rng.uniform(0.0, max_angle)
    return np.r_[np.cos(0.5 * angle), np.sin(0.5 * angle) * axis]


def _generator(rng: np.random.Generator | int) -> np.random.Generator:
    if isinstance(rng, np.random.Generator):
        return rng
    if isinstance(rng, bool) or not isinstance(rng, int | np.integer):
        raise InvalidValueError(
            f"rng must be a numpy.random.Generator or an integer seed, got {rng!r}"
        )
    return np.random.default_rng(int(rng))
