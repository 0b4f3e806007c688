"""Operator goals: what each goal asks of the features, target paths, and the arcs fitted to
a shape goal's points."""
