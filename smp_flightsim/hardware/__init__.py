"""The link to the rig's real-time target (docs/hardware-protocol.md): the protocol, its endpoints,
the sensor stage, the set-points, the safety layer, the outer loop, the emulated rig and the
lock-step mode that runs both on simulated time."""
