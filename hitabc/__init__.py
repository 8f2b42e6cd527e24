"""hitabc: a language and toolchain for HiTAB, hierarchical training of agent behaviors."""

__version__ = "0.1.0"

__all__ = ["__version__"]
