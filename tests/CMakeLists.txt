# Cross-module integration tests.
