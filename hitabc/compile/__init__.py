"""Compile phase: parameter binding, specialisation, conflict detection, library emission."""

from .compiler import LIBRARY_FORMAT, LIBRARY_VERSION, Compiler, compile_program

__all__ = ["LIBRARY_FORMAT", "LIBRARY_VERSION", "Compiler", "compile_program"]
