"""The stage graph: each stage a function of its inputs and parameters, stored in a session."""
