"""Command-line tools: the benchmark, the demo, send_target, figures."""
