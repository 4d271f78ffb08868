"""The datasheet's tests, one per module (each returns a :class:`..harness.TestResult`)."""
