"""The .hitab grammar, shipped as package data."""
