"""The paper's experiments as data: one TOML file per scenario (see `smp_flightsim.paper.scenario`)."""
