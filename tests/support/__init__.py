"""Helpers shared by the tests: synthetic sessions, studio copies, toy objects. Not collected
(no test_ names): a helper is imported, never run as a test module."""
