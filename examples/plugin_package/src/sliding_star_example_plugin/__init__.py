"""An example controller plug-in for the Sliding Star testbed (entry point ``example-task-pid``)."""
