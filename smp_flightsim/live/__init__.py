"""Live telemetry: aircraft motion streamed from a running simulator (JSBSim, FlightGear)."""
