"""Particle state as structure-of-arrays (float64), with insertion and removal."""
from __future__ import annotations

import numpy as np


class ParticleState:
    """Arrays of N spheres.  Ids are permanent and increase with insertion order, and
    removal keeps the order, so index order is id order (the reference's neighbour list
    relies on it; the numba backend may permute the arrays in space, see
    refdem_numba.backend.NumbaEngine.reorder, and :meth:`snapshot` restores id order)."""

    FIELDS = ("ids", "x", "v", "omega", "radius", "mass", "inertia", "mat", "force", "torque")

    def __init__(self) -> None:
        self.ids = np.zeros(0, dtype=np.int64)
        self.x = np.zeros((0, 3))
        self.v = np.zeros((0, 3))
        self.omega = np.zeros((0, 3))
        self.radius = np.zeros(0)
        self.mass = np.zeros(0)
        self.inertia = np.zeros(0)
        self.mat = np.zeros(0, dtype=np.intp)
        self.force = np.zeros((0, 3))
        self.torque = np.zeros((0, 3))
        self.next_id = 0

    def __len__(self) -> int:
        return self.x.shape[0]

    def add(self, x, v, omega, radius, mat, density) -> None:
        """Append particles; mass m = 4/3 π R³ ρ, moment of inertia I = 2/5 m R² (solid sphere)."""
        n = x.shape[0]
        radius = np.asarray(radius, float).reshape(n)
        mass = (4.0 / 3.0) * np.pi * radius**3 * np.asarray(density, float).reshape(n)
        new = dict(ids=np.arange(self.next_id, self.next_id + n, dtype=np.int64), x=x, v=v,
                   omega=omega, radius=radius, mass=mass, inertia=0.4 * mass * radius**2,
                   mat=np.asarray(mat, dtype=np.intp).reshape(n),
                   force=np.zeros((n, 3)), torque=np.zeros((n, 3)))
        for f in self.FIELDS:
            setattr(self, f, np.concatenate([getattr(self, f), np.asarray(new[f], dtype=getattr(self, f).dtype)]))
        self.next_id += n

    def remove(self, mask: np.ndarray) -> int:
        """Remove particles where ``mask`` is True; return how many."""
        keep = ~mask
        for f in self.FIELDS:
            setattr(self, f, getattr(self, f)[keep])
        return int(mask.sum())

    def kinetic_energy(self) -> tuple[float, float]:
        """(translational, rotational) kinetic energy, J."""
        kt = 0.5 * float(np.dot(self.mass, np.einsum("ij,ij->i", self.v, self.v)))
        kr = 0.5 * float(np.dot(self.inertia, np.einsum("ij,ij->i", self.omega, self.omega)))
        return kt, kr

    def snapshot(self, names) -> dict:
        """Copies of the fields ``names``, in id order (an engine may have permuted its
        particles in memory to keep neighbours close, e.g. the numba backend's reorder)."""
        ids = self.ids
        if ids.shape[0] > 1 and np.any(ids[1:] < ids[:-1]):
            order = np.argsort(ids, kind="stable")
            return {n: getattr(self, n)[order] for n in names}
        return {n: getattr(self, n).copy() for n in names}


class StateHooks:
    """The run driver's particle hooks (:class:`refdem.driver.StepEngine`) for an engine that
    keeps its particles in a :class:`ParticleState` (``self.state``) and its materials in a
    :class:`refdem.reference.engine.MaterialTables` (``self.tables``): the reference and numba
    both do, so both inherit these instead of writing them twice."""

    def add_particles(self, x, v, omega, radius, material) -> None:
        """Append particles; ``material`` one name or one per particle (mass from the density)."""
        k = x.shape[0]
        names = [material] * k if isinstance(material, str) else list(material)
        mat = np.array([self.tables.index[m] for m in names], dtype=np.intp)
        self.state.add(x, v, omega, radius, mat, self.tables.density[mat])

    def remove_particles(self, mask) -> int:
        """Remove the particles where ``mask`` is True; return how many."""
        return self.state.remove(mask)
