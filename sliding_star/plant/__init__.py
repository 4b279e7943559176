"""The MuJoCo plant of every robot behind drives and sensors (``plant``), its timed events
(``events``: faults, payload changes) and its effects (``effects``: hysteresis, sensors, backlash
encoders; ``friction``: LuGre)."""
