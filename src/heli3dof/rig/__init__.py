"""Running controllers on a rig in real time: the rig interface (``base``), its protocol
(``protocol``), backends (``udp``, ``quanser``), the simulated rig (``server``), the real-time
loop (``realtime``, ``supervisor``, ``hil``) and a rig run against its simulation
(``replay``). docs/rig.md describes them."""
