//! Test-only builds of units; see the package description.
