"""The simulation runtime: the vectorised 2D world, context targets and primitives, with a
per-agent reference implementation of the same as the test oracle."""

from hitabc.runtime.primitives import (
    ACTIONS,
    FEATURES,
    catalog_with_user_primitives,
    load_user_module,
    register_action,
    register_feature,
    sense_ahead,
    unimplemented,
    unregister,
)
from hitabc.runtime.targets import Resolved, TargetResolver, target_key
from hitabc.runtime.world import World, WorldParams, wrap_angle

__all__ = [
    "ACTIONS",
    "FEATURES",
    "Resolved",
    "TargetResolver",
    "World",
    "WorldParams",
    "catalog_with_user_primitives",
    "load_user_module",
    "register_action",
    "register_feature",
    "sense_ahead",
    "target_key",
    "unimplemented",
    "unregister",
    "wrap_angle",
]
