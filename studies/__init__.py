"""Study definitions: built-in scenes, the paper's experiments and the benchmarks."""
