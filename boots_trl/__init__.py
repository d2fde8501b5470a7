"""boots_trl: TorchRL-native model-based bootstrapping planning (Dong, Luo, Ma; ICML 2020)."""

from __future__ import annotations

__version__ = "0.1.0"
