"""Motion fidelity: what the pilot feels in the aircraft and on the platform (`report`), and the frequency response of the whole motion system (`omct`)."""
