"""Double-integrator agents: the state is (position, velocity), the input an acceleration.

Continuous time ``p'' = a`` with the acceleration held constant over each unit step (zero-order
hold). The discretisation is **exact** (no Euler step): integrating over ``[t, t+1]`` with
``a`` constant gives

``p(t+1) = p(t) + v(t) + a(t) / 2``,    ``v(t+1) = v(t) + a(t)``,

i.e. ``x(t+1) = A x(t) + B a(t)`` with ``x = (p, v)`` in ``R^4`` and

``A = [[I, I], [0, I]]``,    ``B = [[I/2], [I]]``    (``I`` the 2x2 identity).

The bounds (``||a|| <= a_max``, ``||v|| <= u_p``) belong to the game and the controllers
(:mod:`encircle.tube.double_integrator`), not to the model.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from encircle.dynamics.base import Dynamics
from encircle.errors import ValidationError

__all__ = ["DoubleIntegrator", "DOUBLE_INTEGRATOR", "di_matrices"]


def di_matrices() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``(A, B)`` of the exact zero-order-hold discretisation (4x4 and 4x2, fresh copies)."""
    eye = np.eye(2)
    A = np.block([[eye, eye], [np.zeros((2, 2)), eye]])
    B = np.vstack([0.5 * eye, eye])
    return A, B


def _as_rows(value: ArrayLike, width: int, field: str) -> NDArray[np.float64]:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise ValidationError(f"{field} must be numbers, got {value!r:.80}") from None
    if arr.ndim == 0 or arr.shape[-1] != width:
        raise ValidationError(f"{field} must have shape (..., {width}), got shape {arr.shape}")
    return arr


class DoubleIntegrator(Dynamics):
    """Planar double integrator, exact discretisation with unit step (module docstring).

    A state is ``(p_x, p_y, v_x, v_y)``; states are stored row-wise, shape ``(..., 4)``.
    """

    name = "double-integrator"
    state_dim = 4

    def step(
        self,
        state: NDArray[np.float64],
        u: NDArray[np.float64],
        out: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """``(p + v + a/2, v + a)`` row-wise, into ``out`` if given (``out`` may be ``state``).

        The position is computed as ``(p + v) + 0.5 * a`` and the velocity as ``v + a``,
        in that order, so the same inputs give the same bits on every platform.
        """
        x = _as_rows(state, 4, "state")
        a = _as_rows(u, 2, "acceleration")
        p, v = x[..., 0:2], x[..., 2:4]
        new_p = (p + v) + 0.5 * a
        new_v = v + a
        if out is None:
            res: NDArray[np.float64] = np.concatenate(np.broadcast_arrays(new_p, new_v), axis=-1)
            return res
        out[..., 0:2] = new_p
        out[..., 2:4] = new_v
        return out

    def position(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """The position part ``state[..., 0:2]`` (a view)."""
        return _as_rows(state, 4, "state")[..., 0:2]

    def velocity(self, state: NDArray[np.float64]) -> NDArray[np.float64]:
        """The velocity part ``state[..., 2:4]`` (a view)."""
        return _as_rows(state, 4, "state")[..., 2:4]

    def initial_state(
        self, position: NDArray[np.float64], velocity: ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """States ``(position, velocity)``, shape ``(..., 4)``; at rest if ``velocity`` is None.

        Raises
        ------
        ValidationError
            If ``position`` or ``velocity`` is not ``(..., 2)``, if their shapes do not
            broadcast, or if a value is not finite.
        """
        p = _as_rows(position, 2, "position")
        v = np.zeros_like(p) if velocity is None else _as_rows(velocity, 2, "velocity")
        try:
            p, v = np.broadcast_arrays(p, v)
        except ValueError:
            raise ValidationError(
                f"velocity shape {v.shape} does not match position shape {p.shape}"
            ) from None
        res = np.concatenate([p, v], axis=-1)
        if not np.all(np.isfinite(res)):
            raise ValidationError("initial position and velocity must be finite")
        return res

    def matrices(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(A, B)`` with ``A = [[I, I], [0, I]]``, ``B = [[I/2], [I]]`` (fresh copies)."""
        return di_matrices()


#: The shared instance (the model has no parameters).
DOUBLE_INTEGRATOR = DoubleIntegrator()
