"""mrobs synth: T-S quarter-car model, certified LMI gain synthesis, generated gain tables."""
