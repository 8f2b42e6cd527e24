"""The paper's task as a plug-in of the generic pieces: line-formation quality relative to
the goal, and the evaluation of the four formations across Mid counts and seeds."""
