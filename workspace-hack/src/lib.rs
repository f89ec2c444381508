//! Nothing: see the package description (feature unification only).
