"""The Python API (docs/api.md): the functions and types every face of hitabc uses."""
