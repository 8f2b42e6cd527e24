"""Compile phase: parameter binding, specialisation, conflict detection, library emission."""

from hitabc.compiler.compiler import Compiler, compile_program

__all__ = ["Compiler", "compile_program"]
