"""Command-line tools: peakforce-plan, peakforce-bench, peakforce-compare."""
