"""The closed vocabularies of hitabc, each defined once: reserved state names, group-feature
aggregators, the kinds and types a library holds, learners and input transforms, and the
operators of authored conditions. The language, the library, the learners and the runtime all
read them from here."""

from __future__ import annotations

#: Reserved states of every HFA.
START, DONE = "Start", "Done"
RESERVED_STATES = (START, DONE)
#: Built-in features: `Done`, the flag of the level below (its sub-behavior finished), and
#: `Finished`, the flag of the reading HFA's own level (it has reached Done since it was
#: entered: a restart after finishing, not a first start). Each maps to its library kind.
FINISHED = "Finished"
BUILTIN_FEATURES = {DONE: "done", FINISHED: "finished"}
#: Their library kinds: features that read a Done flag.
FLAG_FEATURE_KINDS = tuple(BUILTIN_FEATURES.values())

#: Group-feature aggregators (docs/language.md).
AGGREGATORS = ("Max", "Min", "Average", "Range", "Sum", "Variation")

#: Library files (docs/library-format.md).
LIBRARY_FORMAT = "hitabc-library"
#: The version of the library JSON Schema (hitabc/library/schemas/library.schema.json) that
#: every library file names in `schema_version`; its `$id` ends in the same number.
LIBRARY_SCHEMA_VERSION = 2
LIBRARY_SCHEMA_ID = f"https://hitabc.dev/schemas/library/{LIBRARY_SCHEMA_VERSION}.json"
LIBRARY_KINDS = ("compiled", "trained")
OWNER_KINDS = ("agent", "controller")
STATE_KINDS = ("start", "done", "atomic", "behavior", "joint")
FEATURE_TYPES = ("angle", "flag", "number")
#: Where a closest-agent target looks: my group, my own group's members, my parent's groups.
SCOPES = ("group", "mine", "parent", "grandparent")
TARGET_RANKS = (1, 2)

#: Transition functions: learned by a tree or k-NN, or authored ("constant" holds no model).
TRAINABLE_LEARNERS = ("tree", "knn")
LEARNERS = ("constant", *TRAINABLE_LEARNERS)
#: How a feature enters a learner: as it is, an angle as its cosine or sine, or an angle
#: as degrees in [0, 360) ("turn": the signed angle's cut moved from +-180 to 0).
TRANSFORMS = ("identity", "cos", "sin", "turn")

#: Operators of authored conditions.
UNARY_OPS = ("not", "neg")
BINARY_OPS = ("+", "-", "*", "/", "<", "<=", ">", ">=", "==", "!=", "and", "or")
