"""famc.conformance — conformance bitstreams, runner, metrics."""
