"""What is run by hand rather than by the node: SocNav1 data, training, evaluation,
benchmarks, accuracy reports, heat maps, studies and the architecture `search`."""
