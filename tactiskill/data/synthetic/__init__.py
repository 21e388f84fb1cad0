"""Synthetic TactiDex: simulated human demonstrations with a physically modelled glove."""

from .generate import generate_synthetic

__all__ = ["generate_synthetic"]
