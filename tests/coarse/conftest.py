"""Shared fixtures of the coarse-graining tests: random particle sets in small boxes, the reference case."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from coarse.fields import Contacts, Particles
from coarse.grid import Domain

REFERENCE = Path(__file__).resolve().parents[2] / "dem_cases" / "data" / "cg_reference"
D = 0.002  # particle diameter used throughout, m


def random_particles(rng, domain: Domain, n: int, margin: float = 0.0, drift=(0.0, 0.0, 0.0)) -> Particles:
    """n particles uniformly inside the box (``margin`` m from non-periodic faces), mixed masses."""
    lo = np.array(domain.lo) + np.where(domain.periodic, 0.0, margin)
    hi = np.array(domain.hi) - np.where(domain.periodic, 0.0, margin)
    pos = rng.uniform(lo, hi, (n, 3))
    vel = rng.normal(0.0, 0.1, (n, 3)) + np.asarray(drift)
    return Particles(pos, vel, rng.uniform(0.5e-5, 1.5e-5, n), np.full(n, D / 2))


def random_contacts(rng, domain: Domain, particles: Particles, n: int) -> Contacts:
    """n 'contacts' between random pairs closer than 1.5 d (minimum image), with random forces."""
    pos = particles.position
    i = rng.integers(0, len(pos), 20 * n)
    j = rng.integers(0, len(pos), 20 * n)
    b = domain.minimum_image(pos[i] - pos[j])
    keep = (np.linalg.norm(b, axis=1) < 1.5 * D) & (i != j)
    i, j = i[keep][:n], j[keep][:n]
    return Contacts(pos[i], pos[j], rng.normal(0.0, 1e-3, (len(i), 3)))


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture
def periodic_box():
    return Domain((0.0, 0.0, 0.0), (0.016, 0.012, 0.02), (True, True, True))


@pytest.fixture
def walled_box():
    return Domain((0.0, 0.0, -0.002), (0.016, 0.012, 0.02), (True, True, False))


@pytest.fixture
def closed_box():
    return Domain((-0.008, -0.008, 0.0), (0.008, 0.008, 0.016), (False, False, True))
