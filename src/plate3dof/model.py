"""Matrices of the equations of motion, state-space form, the paper's normalised form, statics.

    M qdd + B qd + K q = F(t),   F = G (k*h + b*dh)                 (docs/model.md)
    G = [g_1 .. g_4],  g_j = (1, -y_j, x_j)  (paper eq. 1: w_A = w + x_A phi_y - y_A phi_x)
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .linear_system import LinearSystem
from .params import PlateParams


@dataclass(frozen=True, eq=False)
class PlateModel:
    """All matrices of one parameter set, computed once. q = (w, phi_x, phi_y), s = (q, qd)."""

    p: PlateParams

    @cached_property
    def G(self) -> np.ndarray:
        """3x4: column j maps support j's vertical force to generalised forces (and q to w_j)."""
        p = self.p
        return np.vstack([np.ones(4), -p.y, p.x])

    @cached_property
    def M(self) -> np.ndarray:
        p = self.p
        return np.array([[p.m, 0.0, 0.0], [0.0, p.Jx, -p.Dxy], [0.0, -p.Dxy, p.Jy]])

    @cached_property
    def Minv(self) -> np.ndarray:
        return self.system.Minv

    def _support_sum(self, c: np.ndarray) -> np.ndarray:
        """sum_j c_j g_j g_j^T, summed support by support (not by BLAS): exactly symmetric, and
        exactly 0 where the supports' terms cancel, so symmetric plates stay decoupled."""
        G = self.G
        return sum(c[j] * np.outer(G[:, j], G[:, j]) for j in range(4))

    @cached_property
    def K(self) -> np.ndarray:
        return self._support_sum(self.p.k)

    @cached_property
    def B(self) -> np.ndarray:
        return self._support_sum(self.p.b)

    # --- state space: sd = A s + Bh h + Br dh ---------------------------------------------------
    @cached_property
    def system(self) -> LinearSystem:
        """The plate as one linear mechanical system, inputs u = h: Fu = G diag(k),
        Fdu = G diag(b). Its exact stepper is plate3dof.stepper.ExactStepper."""
        return LinearSystem(self.M, self.B, self.K, self.G * self.p.k, self.G * self.p.b)

    @cached_property
    def A(self) -> np.ndarray:
        return self.system.A

    @cached_property
    def Bh(self) -> np.ndarray:
        return self.system.Bu

    @cached_property
    def Br(self) -> np.ndarray:
        """Also the velocity jump per unit jump of h (Heaviside through the dampers)."""
        return self.system.Bdu

    def force(self, h: np.ndarray, dh: np.ndarray) -> np.ndarray:
        """Generalised excitation F = G Phi, Phi_j = k_j h_j + b_j dh_j (paper eq. 8)."""
        return self.G @ self.phi(h, dh)

    def phi(self, h: np.ndarray, dh: np.ndarray) -> np.ndarray:
        return self.p.k * np.asarray(h) + self.p.b * np.asarray(dh)

    # --- the paper's normalised form (7): D = diag(1/m, 1/Jx, 1/Jy) ----------------------------
    @cached_property
    def D(self) -> np.ndarray:
        return np.diag(1.0 / np.diag(self.M))

    def normalised(self) -> dict[str, np.ndarray]:
        """Paper eq. (7)/(10): unit-diagonal mass matrix (s23, s32), a_ij = (D K)_ij,
        b_ij = (D B)_ij, and the map from Phi to F_j = (D G Phi)_j."""
        return {"M": self.D @ self.M, "a": self.D @ self.K, "b": self.D @ self.B,
                "F_of_Phi": self.D @ self.G}

    # --- statics and energy --------------------------------------------------------------------
    @cached_property
    def static_deflection(self) -> np.ndarray:
        """q_s solving K q_s = (-m g, 0, 0): gravity acts at T, so it exerts no moment about T."""
        return np.linalg.solve(self.K, np.array([-self.p.m * self.p.g, 0.0, 0.0]))

    @cached_property
    def static_loads(self) -> np.ndarray:
        """Q0_j = -k_j g_j^T q_s (compression positive); they sum to m g."""
        return -self.p.k * (self.G.T @ self.static_deflection)

    def equilibrium(self, h: np.ndarray) -> np.ndarray:
        """State at rest in equilibrium on constant support heights h: K q = G diag(k) h."""
        return self.system.equilibrium(h)

    def energy(self, s: np.ndarray, h: np.ndarray) -> np.ndarray:
        """E_k + E_p (docs/model.md) for states s (..., 6) and support heights h (..., 4)."""
        s = np.asarray(s)
        q, qd = s[..., :3], s[..., 3:]
        ek = 0.5 * np.einsum("...i,ij,...j->...", qd, self.M, qd)
        delta = q @ self.G - np.asarray(h)
        return ek + 0.5 * np.sum(self.p.k * delta ** 2, axis=-1)
